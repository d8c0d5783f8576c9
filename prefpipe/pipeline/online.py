"""PPO from a random policy with a reward model learned online: what train_baseline and scratch
share (they differ in who answers the queries and on which schedule)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from prefpipe.config import BaselineConfig, Params
from prefpipe.data import Rollouts
from prefpipe.oracle import PreferenceSource
from prefpipe.pipeline.items import ResolvedTask
from prefpipe.pipeline.models import new_model
from prefpipe.training import (
    PreferenceLearner,
    RelabelingPPO,
    collect_episodes,
    make_ppo,
    make_venv,
    seed_envs,
    set_single_thread,
    train_with_preferences,
)
from prefpipe.wrappers import LearnedReward, RecordingVecEnv


@dataclass
class OnlineRun:
    """A finished run: the policy, its envs and recorder (``rec.curve``: one row per training
    episode), the learned reward with its queries and fits, and the timing figures."""

    model: RelabelingPPO
    venv: VecEnv
    rec: RecordingVecEnv
    learner: PreferenceLearner
    timing: dict[str, float]


def train_from_scratch(
    params: Params,
    rt: ResolvedTask,
    seed: int,
    schedule: BaselineConfig,
    source: Callable[[Rollouts], PreferenceSource],
    *,
    progress: Callable[[str], None] = print,
) -> OnlineRun:
    """PPO from a random policy for ``task.<name>.baseline_steps`` env steps, on a reward model
    learned from preferences on the way (Christiano et al. 2017).

    First ``schedule.initial_queries`` queries are cut from the random initial policy's
    episodes and answered by ``source(those episodes)`` (a teacher scales its thresholds by
    their returns), and the model is fitted on them before the first PPO update; then PPO and
    ``schedule.online`` queries alternate, each batch followed by a warm-start refit. ``seed``
    seeds PPO, the envs (env i: ``1000 * seed + i``), the reward model and the choice of queries.
    """
    set_single_thread()
    cfg = rt.cfg
    rng = np.random.default_rng(seed)
    reward = new_model(params, rt, seed)
    venv, rec = make_venv(rt.task, cfg, oracle_weight=cfg.preference_weight)
    model = make_ppo(venv, cfg.ppo, seed)
    seed_envs(venv, seed)
    model.reward_fn = LearnedReward(reward, bfloat16=params.reward_model.bfloat16)
    model.recorder = rec
    collect_episodes(model, venv, rec, min_steps=schedule.initial_queries * cfg.segment_length)
    first = rec.recent_rollouts()
    learner = PreferenceLearner(
        reward,
        source(first),
        params.reward_model,
        cfg.segment_length,
        end_fraction=params.queries.end_fraction,
        pairing=params.queries.pairing,
        episode_uniform=params.queries.episode_uniform,
        candidates=schedule.online.candidates,
        selection=schedule.online.selection,
        tail_fraction=schedule.tail_fraction,
    )
    learner.query(first, schedule.initial_queries, rng)
    learner.fit(rng, params.reward_model.epochs, normalize=True, step=0)
    rec.curve.clear()
    rec.num_steps = 0
    timing = train_with_preferences(
        model, rec, cfg.baseline_steps, learner, schedule.online, rng, progress
    )
    return OnlineRun(model, venv, rec, learner, timing)


def train_on_env_reward(
    params: Params, rt: ResolvedTask, seed: int, *, progress: Callable[[str], None] = print
) -> tuple[RelabelingPPO, VecEnv, RecordingVecEnv, dict[str, float]]:
    """Plain PPO on the env reward R_beta for ``task.<name>.baseline_steps`` env steps, seeded
    as :func:`train_from_scratch` is; no reward model (fit_reward fits R^_beta for the audit).
    Returns the policy, its envs, the recorder (``rec.curve``: one row per training episode)
    and the timing figures."""
    set_single_thread()
    cfg = rt.cfg
    venv, rec = make_venv(rt.task, cfg, oracle_weight=cfg.preference_weight)
    model = make_ppo(venv, cfg.ppo, seed)
    seed_envs(venv, seed)
    model.reward_fn, model.recorder = None, rec
    rng = np.random.default_rng(seed)  # no learner: neither the schedule nor rng is used
    timing = train_with_preferences(
        model, rec, cfg.baseline_steps, None, params.baseline.online, rng, progress
    )
    return model, venv, rec, timing
