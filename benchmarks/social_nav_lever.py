"""Does social navigation's learned R^_H value the lever a[2] where the true R_p does?

R_p per step is w * F, w = (a[2] + 1) / 2 the share of the SFM force the robot applies and F the
clipped force's norm over its cap. A reward that learned the preference pays more for a[2] = +1
than for a[2] = -1 where F > 0, in proportion to F. Prints that difference on the stored rollouts.

    python benchmarks/social_nav_lever.py <workspace of a finished run> social_nav-<seed>
"""

import sys
from pathlib import Path

import numpy as np
import torch
from scipy import stats

from prefpipe.config import load_params
from prefpipe.data import Rollouts, reward_inputs
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.models import load_reward


def main() -> None:
    torch.set_num_threads(1)
    root, run = Path(sys.argv[1]), sys.argv[2]
    task = run.rsplit("-", 1)[0]
    p = load_params(root / "params.yaml")
    ro = Rollouts.load(root / "data" / "rollouts" / f"{run}.npz")
    m = load_reward(root / "data" / "reward" / f"{run}.pt", resolve_task(p, task))
    obs, act, feat = ro.obs, ro.act, ro.features
    w = (act[:, 2].clip(-1, 1) + 1) / 2
    intensity = feat[:, 0]  # w * F
    force = np.where(w > 0.05, intensity / np.maximum(w, 1e-6), np.nan)  # F
    hi, lo = act.copy(), act.copy()
    hi[:, 2], lo[:, 2] = 1.0, -1.0
    d = m.predict(reward_inputs(obs, hi, 0.0)) - m.predict(reward_inputs(obs, lo, 0.0))
    ok = ~np.isnan(force)
    near, far = ok & (force > 0.1), ok & (force < 0.02)
    r = m.predict(reward_inputs(obs, act, 0.0))
    rho = stats.spearmanr(d[ok], force[ok]).statistic
    print(f"{run}: {len(d)} steps; a[2] mean {act[:, 2].mean():.2f}, std {act[:, 2].std():.2f}")
    print(f"F mean {np.nanmean(force):.3f}; steps with F > 0.1: {np.nanmean(force > 0.1):.2f}")
    print(f"true R_p(a[2]=+1) - R_p(a[2]=-1) = F: mean {np.nanmean(force):.3f} per step")
    print(f"R^_H(a[2]=+1) - R^_H(a[2]=-1): mean {d.mean():.4f}; F > 0.1: {d[near].mean():.4f};")
    print(f"  F < 0.02: {d[far].mean():.4f}; Spearman with F {rho:.3f}")
    print(f"R^_H per-step std {r.std():.4f}; |lever effect| / std {np.abs(d).mean() / r.std():.3f}")


if __name__ == "__main__":
    main()
