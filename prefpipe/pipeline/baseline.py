"""Step 1 (train_baseline): pi_beta, and the tanh baseline reward model R^_beta."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from prefpipe.config import Params
from prefpipe.io import atomic_path, write_tsv
from prefpipe.pipeline.curves import curve_rows, tail_stats
from prefpipe.pipeline.models import REWARD_BETA_FILE, input_dim, new_model
from prefpipe.pipeline.oracles import oracle_for
from prefpipe.policy_io import save_policy
from prefpipe.tasks import get_task
from prefpipe.training import (
    PreferenceLearner,
    collect_episodes,
    make_ppo,
    make_venv,
    seed_envs,
    set_single_thread,
    train_with_preferences,
)
from prefpipe.wrappers import LearnedReward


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
    oracle labels segments of its training episodes, and R^_beta is fitted on them at the end.
    Either way the sweep mixes two tanh models of the same scale, as the paper requires.
    Writes the policy and ``reward_beta.pt`` into ``out_dir``. ``seed`` seeds PPO, the envs
    (env i: ``1000 * seed + i``), the reward model and the choice of queries.
    """
    set_single_thread()
    task = get_task(task_name)
    cfg = params.task_config(task_name)
    bl = params.baseline
    rng = np.random.default_rng(seed)
    r_beta = new_model(params, input_dim(task, cfg), seed)
    learner = PreferenceLearner(
        r_beta,
        oracle_for(task, params, baseline=True),
        params.reward_model,
        cfg.segment_length,
        end_fraction=params.queries.end_fraction,
        pairing=params.queries.pairing,
        episode_uniform=params.queries.episode_uniform,
        candidates=bl.online.candidates,
        selection=bl.online.selection,
    )
    estimated = cfg.baseline_reward == "estimated"
    venv, rec = make_venv(task, cfg, oracle_weight=cfg.preference_weight)
    model = make_ppo(venv, cfg.ppo, seed)
    seed_envs(venv, seed)
    model.reward_fn, model.recorder = (LearnedReward(r_beta) if estimated else None), rec
    # Label segments of the initial (random) policy's rollouts first; with ``estimated`` fit
    # R^_beta on them before the first PPO update, then alternate PPO and refits.
    collect_episodes(model, venv, rec, min_steps=bl.initial_queries * cfg.segment_length)
    learner.query(rec.recent_rollouts(), bl.initial_queries, rng)
    if estimated:
        learner.fit(rng, params.reward_model.epochs, normalize=True, step=0)
    rec.curve.clear()
    rec.num_steps = 0
    timing = train_with_preferences(
        model, rec, cfg.baseline_steps, learner, bl.online, rng, progress, refit=estimated
    )
    if not estimated:
        t0 = time.perf_counter()
        learner.fit(rng, params.reward_model.epochs, normalize=True, step=model.num_timesteps)
        timing["fit_seconds"] += time.perf_counter() - t0
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(model, venv, tmp)
        learner.model.save(tmp / REWARD_BETA_FILE, meta={"task": task_name, "kind": "beta"})
        write_tsv(learner.history, tmp / "reward_fits.tsv")
    write_tsv(curve_rows(rec.curve), curve_path)
    last_fit = {k: v for k, v in learner.history[-1].items() if k != "step"}
    return {
        "steps": int(model.num_timesteps),
        "reward": cfg.baseline_reward,
        **timing,
        **tail_stats(rec.curve),
        "reward_model": {
            "queries": learner.n_queries,
            **{f"final_{k}": v for k, v in last_fit.items()},
        },
    }
