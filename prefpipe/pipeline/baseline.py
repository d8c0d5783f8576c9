"""Step 1 (train_baseline): pi_beta, and the tanh baseline reward model R^_beta."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from prefpipe.config import Params
from prefpipe.io import atomic_path, write_tsv
from prefpipe.pipeline.curves import curve_rows, tail_stats
from prefpipe.pipeline.models import REWARD_BETA_FILE
from prefpipe.pipeline.online import train_from_scratch
from prefpipe.pipeline.oracles import oracle_for
from prefpipe.policy_io import save_policy
from prefpipe.tasks import get_task


def train_baseline(
    params: Params,
    task_name: str,
    seed: int,
    out_dir: Path,
    curve_path: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Step 1: pi_beta, and the tanh baseline reward model R^_beta.

    ``estimated`` (the paper's choice for Hopper and LunarLander): PPO trains on R^_beta, learned
    online from a 0%-error oracle on R_beta. ``env``: PPO trains on R_beta itself, while the same
    oracle labels segments of its training episodes, and R^_beta is fitted on them at the end
    (the audit reports it; the sweep then mixes R_beta itself with R^_H).
    Writes the policy and ``reward_beta.pt`` into ``out_dir``. ``seed`` seeds PPO, the envs
    (env i: ``1000 * seed + i``), the reward model and the choice of queries.
    """
    cfg = params.task_config(task_name)
    task = get_task(task_name)
    run = train_from_scratch(
        params,
        task_name,
        seed,
        params.baseline,
        lambda _: oracle_for(task, params, baseline=True),
        learned=cfg.baseline_reward == "estimated",
        progress=progress,
    )
    model, venv, rec, learner = run.model, run.venv, run.rec, run.learner
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(model, venv, tmp)
        learner.model.save(tmp / REWARD_BETA_FILE, meta={"task": task_name, "kind": "beta"})
        write_tsv(learner.history, tmp / "reward_fits.tsv")
    write_tsv(curve_rows(rec.curve), curve_path)
    last_fit = {k: v for k, v in learner.history[-1].items() if k != "step"}
    return {
        "steps": int(model.num_timesteps),
        "reward": cfg.baseline_reward,
        **run.timing,
        **tail_stats(rec.curve),
        "reward_model": {
            "queries": learner.n_queries,
            **{f"final_{k}": v for k, v in last_fit.items()},
        },
    }
