"""Step 6 (sweep): one Omega policy, PPO bootstrapped from pi_beta on the scalarized reward."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.utils import update_learning_rate

from prefpipe.config import Params, ParamsError
from prefpipe.data import Rollouts
from prefpipe.io import atomic_path, write_tsv
from prefpipe.pairs import query_segments
from prefpipe.pipeline.curves import curve_rows, tail_stats
from prefpipe.pipeline.items import ResolvedTask, SweepItem, label_source, resolve_task
from prefpipe.pipeline.models import learned_reward_fn, load_reward
from prefpipe.pipeline.oracles import oracle_for
from prefpipe.pipeline.queries import load_labelled
from prefpipe.policy_io import load_policy, save_policy
from prefpipe.training import (
    PreferenceLearner,
    make_venv,
    seed_envs,
    set_single_thread,
    train_with_preferences,
    warmup_critic,
)
from prefpipe.wrappers import (
    EnvReward,
    LearnedReward,
    RewardFn,
    Scalarized,
    Standardized,
)

REWARD_HUMAN_FILE = "reward_human.pt"
"""In a sweep folder: this item's own copy of R^_H, refitted online."""


def baseline_term(params: Params, rt: ResolvedTask, reward_beta: Path) -> RewardFn:
    """The reward pi_beta was trained on: R_beta itself with ``task.<name>.baseline_reward: env``
    (the env reward; R^_beta, fitted on the side, is then only audited), R^_beta with
    ``estimated`` (the paper's setting for LunarLander and Hopper). A sweep on R^_beta after pi_beta
    trained on R_beta moved even Omega = (1, 0) away from pi_beta: at LunarLander seeds 5-9 its
    metric differed from pi_beta's by -27..+16 points (reports/lunar-fresh at bf0c61e)."""
    if rt.cfg.baseline_reward == "env":
        return EnvReward()
    return learned_reward_fn(rt, reward_beta, params.reward_model.bfloat16)


def standardized(fn: RewardFn, rollouts: Rollouts) -> Standardized:
    """``fn`` to mean 0, std 1 on the real steps of ``rollouts`` (their env rewards included, for
    :class:`EnvReward`)."""
    r = np.asarray(fn(rollouts.obs, rollouts.act, rollouts.env_reward), dtype=np.float64)
    return Standardized(fn, float(r.mean()), float(max(r.std(), 1e-3)))


@contextmanager
def annealed_learning_rate(model: PPO, total_steps: int) -> Iterator[None]:
    """Inside: PPO update k of the next ``total_steps`` env steps (K updates of
    ``n_steps x n_envs`` each, K rounded up) runs at ``learning_rate x (1 - (k - 1) / K)``: full
    rate first, ``1/K`` of it last, as CleanRL's ``anneal_lr``. The sweep's policy is its last
    iterate; with a constant rate a late update could move it anywhere (Hopper's Omega_H = 1 at
    seed 2 of ce41a67 collapsed in its last 20k steps;
    research/experiments/sweep-lr-anneal-2026-12-24.md). On leaving, the model and its optimizer are
    back at the constant rate, which the saved policy states (and its loader checks).

    SB3's own schedules read the progress of each ``learn`` call, and the sweep calls ``learn``
    once per online-query chunk, so this schedule counts the model's steps itself."""
    constant = model.lr_schedule
    lr0 = float(constant(1.0))  # constant: policy_io loads a float rate
    start = model.num_timesteps
    rollout = model.n_steps * model.n_envs
    updates = max(-(-total_steps // rollout), 1)

    def schedule(_progress_remaining: float) -> float:
        # train() runs after the rollout it learns from: that rollout's steps are counted already
        k = (model.num_timesteps - start) // rollout  # 1 at the first update
        return lr0 * max(1.0 - (k - 1) / updates, 1.0 / updates)

    model.lr_schedule = schedule
    try:
        yield
    finally:
        model.lr_schedule = constant
        update_learning_rate(model.policy.optimizer, lr0)


def train_sweep_policy(
    params: Params,
    item: SweepItem,
    baseline_dir: Path,
    reward_human: Path,
    reward_beta: Path,
    rollouts_path: Path,
    queries_path: Path,
    labels_path: Path,
    out_dir: Path,
    curve_path: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Step 6: PPO bootstrapped from pi_beta on Omega_beta R_beta + Omega_H R^_H.

    The baseline term is the reward pi_beta was trained on (:func:`baseline_term`), so that
    Omega = (1, 0) goes on optimising pi_beta's own objective.

    With the synthetic oracle and Omega_H > 0, new queries are cut from this policy's own
    rollouts and R^_H is refitted as it trains (``sweep.online``).
    """
    omega = item.omega
    if omega is None:
        raise ParamsError(f"sweep {item.name}: needs an Omega (--omega-human)")
    set_single_thread()
    rt = resolve_task(params, item.task)
    cfg = rt.cfg
    rng = np.random.default_rng([item.seed, round(omega.human * 1e6)])
    sw = params.sweep
    rollouts, joined = load_labelled(rollouts_path, queries_path, labels_path)
    r_human = load_reward(reward_human, rt)
    bf16 = params.reward_model.bfloat16
    beta_fn = baseline_term(params, rt, reward_beta)
    human_fn: RewardFn = LearnedReward(r_human, bfloat16=bf16)
    if sw.standardize:  # each on its own data (pi_beta's rollouts), before Omega weighs them
        beta_fn = standardized(beta_fn, rollouts)
        human_fn = standardized(human_fn, rollouts)
    venv, rec = make_venv(rt.task, cfg, oracle_weight=cfg.preference_weight)
    model = load_policy(baseline_dir, venv)
    model.reward_fn = Scalarized(omega.beta, omega.human, beta_fn, human_fn)
    model.recorder = rec
    model.set_random_seed(item.seed)
    seed_envs(venv, item.seed)
    loaded_steps = model.num_timesteps
    warmup_critic(model, sw.critic_warmup_steps)  # at the constant rate
    learner = None
    online = sw.online
    if label_source(params, rt, item.seed) == "oracle" and online.enabled and omega.human > 0:
        learner = PreferenceLearner(
            r_human,  # refitted in place: human_fn follows it (with the first fit's scale)
            oracle_for(rt, params, baseline=False, rollouts=rollouts),
            params.reward_model,
            cfg.segment_length,
            end_fraction=params.queries.end_fraction,
            tail_fraction=params.queries.tail_fraction,
            pairing=params.queries.pairing,
            episode_uniform=params.queries.episode_uniform,
            candidates=online.candidates,
            selection=online.selection,
        )
        a, b = query_segments(rollouts, joined, cfg.segment_length)
        learner.add(a, b, joined[["pref_a", "pref_b"]].to_numpy(dtype=np.float32))
    start_steps = model.num_timesteps
    with annealed_learning_rate(model, cfg.sweep_steps):
        timing = train_with_preferences(model, rec, cfg.sweep_steps, learner, online, rng, progress)
        last_lr = float(model.policy.optimizer.param_groups[0]["lr"])
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(model, venv, tmp)
        r_human.save(tmp / REWARD_HUMAN_FILE, meta={"task": item.task, "kind": "human"})
    write_tsv(curve_rows(rec.curve), curve_path)
    return {
        "steps": int(model.num_timesteps - start_steps),
        "critic_warmup_steps": int(start_steps - loaded_steps),
        **timing,
        **tail_stats(rec.curve),
        "queries": learner.n_queries if learner else 0,
        "last_learning_rate": last_lr,
    }
