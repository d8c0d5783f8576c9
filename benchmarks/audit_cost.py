"""What the learned-reward audit costs, against the sweep items it protects (target <= 5%).

Times ``prefpipe.pipeline.reward.audit_rewards`` (held-out episodes of a random policy, pi_beta
and pi_beta with sampled actions, then every learned reward scored on them) on the outputs of a
finished run, and divides by the mean wall time of that run's sweep items of the same task and
seed (``reports/metrics/sweep/<task>-<Omega_H>-<seed>.json``).

    python benchmarks/audit_cost.py --task lunar [--seed 0] [--repeats 3] [--root .]
    python benchmarks/audit_cost.py --from-metrics [--root .]

Run it in the workspace of a finished ``dvc repro`` (it reads data/baseline, data/reward and
data/reward_beta), on an otherwise idle machine. ``--from-metrics`` needs no data: it reads the
audit's own wall time as fit_reward ran it (``audit_seconds``, the preference-pair agreement
included) from the committed metrics, for every task and seed there.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from prefpipe.config import load_params
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.models import learned_reward_fn, load_reward
from prefpipe.pipeline.reward import audit_rewards
from prefpipe.training import set_single_thread
from prefpipe.wrappers import LearnedReward


def _sweep_walls(metrics: Path, run: str) -> list[float]:
    task, seed = run.rsplit("-", 1)
    return [
        json.loads(p.read_text())["wall_seconds"]
        for p in sorted((metrics / "sweep").glob(f"{task}-*-{seed}.json"))
    ]


def from_metrics(metrics: Path) -> None:
    """Ratios from the stages' own timings: fit_reward's ``audit_seconds`` over the mean wall
    time of the same task and seed's sweep items."""
    rows = []
    for path in sorted((metrics / "fit_reward").glob("*.json")):
        audit = json.loads(path.read_text()).get("audit_seconds")
        walls = _sweep_walls(metrics, path.stem)
        if audit is not None and walls:
            rows.append((path.stem, audit, float(np.mean(walls))))
    if not rows:
        raise SystemExit(f"{metrics}: no fit_reward metrics with audit_seconds beside sweep ones")
    for run, audit, sweep in rows:
        print(
            f"{run}: audit {audit:.2f} s, mean sweep item {sweep:.1f} s; audit / sweep item "
            f"{audit / sweep:.3f} (target <= 0.05)"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="lunar", choices=["lunar", "hopper", "social_nav"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--root", type=Path, default=Path())
    ap.add_argument("--from-metrics", action="store_true", help="read fit_reward's timings")
    args = ap.parse_args()
    if args.from_metrics:
        from_metrics(args.root / "reports" / "metrics")
        return
    set_single_thread()
    root, run = args.root, f"{args.task}-{args.seed}"
    params = load_params(root / "params.yaml")
    rt = resolve_task(params, args.task)
    r_human = LearnedReward(load_reward(root / "data" / "reward" / f"{run}.pt", rt))
    r_beta = learned_reward_fn(rt, root / "data" / "reward_beta" / f"{run}.pt")
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        audit_rewards(params, rt, args.seed, root / "data" / "baseline" / run, r_human, r_beta)
        times.append(time.perf_counter() - t0)
    walls = _sweep_walls(root / "reports" / "metrics", run)
    audit = float(np.median(times))
    print(
        f"{run}: audit ({params.audit.episodes} episodes x 3 policies) {audit:.2f} s (median of "
        f"{args.repeats}: {', '.join(f'{t:.2f}' for t in times)})"
    )
    if walls:
        sweep = float(np.mean(walls))
        print(
            f"sweep items of {run}: {len(walls)}, mean wall {sweep:.1f} s; audit / sweep item "
            f"{audit / sweep:.3f} (target <= 0.05)"
        )


if __name__ == "__main__":
    main()
