"""The paper's Q3 (scratch): preference RL from a random policy on R_H alone."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from prefpipe.config import Params
from prefpipe.io import atomic_path, write_tsv
from prefpipe.pipeline.curves import curve_rows, tail_stats
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.online import train_from_scratch
from prefpipe.pipeline.oracles import oracle_for
from prefpipe.policy_io import save_policy

REWARD_HUMAN_FILE = "reward_human.pt"
"""In a scratch folder: R^_H as PPO last trained on it."""

SCRATCH_SEED_OFFSET = 1 << 20
"""Run seed s's scratch run is seeded with ``s + SCRATCH_SEED_OFFSET``: its PPO, envs, reward
model and queries never share a stream with train_baseline's pi_beta of any run seed (those
use the run seed itself)."""


def scratch_seed(seed: int) -> int:
    """The seed of run seed ``seed``'s scratch run (see :data:`SCRATCH_SEED_OFFSET`)."""
    return seed + SCRATCH_SEED_OFFSET


def train_scratch(
    params: Params,
    task_name: str,
    seed: int,
    out_dir: Path,
    curve_path: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Q3: PPO from a random policy on R^_H alone, learned online from the simulated teacher
    ``label.teacher`` (Christiano et al. 2017): no pi_beta, no R^_beta.

    What train_baseline does with ``baseline_reward: estimated``, with the R_H teacher in place
    of the error-free R_beta heuristic and the ``scratch`` query schedule: the teacher's
    thresholds scale with the returns of the random policy's initial episodes, and the run has
    the same env-step budget as pi_beta (``task.<name>.baseline_steps``). Seeded with
    :func:`scratch_seed` (``seed``). Writes the policy, ``reward_human.pt`` and
    ``reward_fits.tsv`` into ``out_dir``, one curve row per training episode into
    ``curve_path``.
    """
    rt = resolve_task(params, task_name)
    run = train_from_scratch(
        params,
        rt,
        scratch_seed(seed),
        params.scratch,
        lambda first: oracle_for(rt, params, baseline=False, rollouts=first),
        progress=progress,
    )
    learner = run.learner
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(run.model, run.venv, tmp)
        meta = {"task": task_name, "kind": "human", "queries": learner.n_queries}
        learner.model.save(tmp / REWARD_HUMAN_FILE, meta=meta)
        write_tsv(learner.history, tmp / "reward_fits.tsv")
    write_tsv(curve_rows(run.rec.curve), curve_path)
    last_fit = {k: v for k, v in learner.history[-1].items() if k not in ("step", "queries")}
    return {
        "steps": int(run.model.num_timesteps),
        "queries": learner.n_queries,
        "teacher": params.label.teacher,
        "fits": len(learner.history),
        **run.timing,
        **tail_stats(run.rec.curve, keys=("env_return", "oracle_return", "metric", "length")),
        **{f"final_{k}": v for k, v in last_fit.items()},
    }
