"""Step 1 (train_baseline): pi_beta, and (on R^_beta) the tanh baseline reward model R^_beta."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from prefpipe.config import Params
from prefpipe.io import atomic_path, write_tsv
from prefpipe.pipeline.curves import curve_rows, tail_stats
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.models import REWARD_BETA_FILE
from prefpipe.pipeline.online import train_from_scratch, train_on_env_reward
from prefpipe.pipeline.oracles import oracle_for
from prefpipe.policy_io import save_policy


def train_baseline(
    params: Params,
    task_name: str,
    seed: int,
    out_dir: Path,
    curve_path: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Step 1: pi_beta, on the reward ``task.<name>.baseline_reward`` names.

    ``estimated`` (the paper's choice for Hopper and LunarLander): PPO trains on R^_beta, learned
    online from a 0%-error oracle on R_beta; the folder also holds ``reward_beta.pt`` and its
    fits (``reward_fits.tsv``). ``env``: plain PPO on R_beta itself; fit_reward fits R^_beta on
    pi_beta's rollouts for the audit (the sweep mixes R_beta itself with R^_H). ``seed`` seeds
    PPO, the envs (env i: ``1000 * seed + i``) and, with ``estimated``, the reward model and the
    choice of queries.
    """
    rt = resolve_task(params, task_name)
    cfg = rt.cfg
    learner = None
    if cfg.baseline_reward == "env":
        model, venv, rec, timing = train_on_env_reward(params, rt, seed, progress=progress)
    else:
        run = train_from_scratch(
            params,
            rt,
            seed,
            params.baseline,
            lambda _: oracle_for(rt, params, baseline=True),
            progress=progress,
        )
        model, venv, rec, timing, learner = run.model, run.venv, run.rec, run.timing, run.learner
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(model, venv, tmp)
        if learner is not None:
            learner.model.save(tmp / REWARD_BETA_FILE, meta={"task": task_name, "kind": "beta"})
            write_tsv(learner.history, tmp / "reward_fits.tsv")
    write_tsv(curve_rows(rec.curve), curve_path)
    out: dict[str, Any] = {
        "steps": int(model.num_timesteps),
        "reward": cfg.baseline_reward,
        **timing,
        **tail_stats(rec.curve),
    }
    if learner is not None:
        last_fit = {k: v for k, v in learner.history[-1].items() if k != "step"}
        out["reward_model"] = {
            "queries": learner.n_queries,
            **{f"final_{k}": v for k, v in last_fit.items()},
        }
    return out
