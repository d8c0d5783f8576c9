"""Step 5 (fit_reward): R^_H, an ensemble of tanh MLPs fitted with the Bradley-Terry loss."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from prefpipe.audit import audit_reward, preference_agreement
from prefpipe.config import Params
from prefpipe.data import Rollouts
from prefpipe.pairs import query_segments
from prefpipe.pipeline.items import ResolvedTask, resolve_task
from prefpipe.pipeline.models import REWARD_BETA_FILE, load_reward, new_model
from prefpipe.pipeline.oracles import heuristic_for, oracle_for
from prefpipe.pipeline.queries import load_labelled
from prefpipe.pipeline.rollouts import run_policy_batch
from prefpipe.reward_model import RewardEnsemble, distinct_step_returns, fit_reward_model
from prefpipe.training import PreferenceLearner
from prefpipe.wrappers import LearnedReward, RewardFn, episode_returns


def fit_human_reward(
    params: Params,
    task_name: str,
    seed: int,
    rollouts_path: Path,
    queries_path: Path,
    labels_path: Path,
    baseline_dir: Path,
    out_path: Path,
    out_beta_path: Path,
) -> dict[str, Any]:
    """Step 5: R^_H, an ensemble of tanh MLPs fitted with the Bradley-Terry loss (initialised
    and shuffled with ``reward_model.seed + seed``), into ``out_path``; and R^_beta, into
    ``out_beta_path`` (:func:`refit_baseline_reward`: fitted on ``reward_model.beta_refit_queries``
    error-free queries of these rollouts, whose noisy episodes show the endings pi_beta's
    training rarely did)."""
    torch.set_num_threads(1)  # measured fastest on 2 cores for these small nets
    rt = resolve_task(params, task_name)
    rollouts, joined = load_labelled(rollouts_path, queries_path, labels_path)
    a, b = query_segments(rollouts, joined, rt.cfg.segment_length)
    labels = joined[["pref_a", "pref_b"]].to_numpy(dtype=np.float32)
    fit_seed = params.reward_model.seed + seed
    model = new_model(params, rt, fit_seed)
    res = fit_reward_model(
        model,
        a,
        b,
        labels,
        params.reward_model,
        np.random.default_rng(fit_seed),
        epochs=params.reward_model.epochs,
    )
    r_beta, beta_fit = refit_baseline_reward(params, rt, seed, rollouts, baseline_dir)
    t0 = time.perf_counter()
    audit = audit_rewards(
        params, rt, seed, baseline_dir, LearnedReward(model), LearnedReward(r_beta), model
    )
    audit_seconds = time.perf_counter() - t0  # benchmarks/audit_cost.py: vs a sweep item's
    model.save(out_path, meta={"task": task_name, "kind": "human", "queries": len(labels)})
    r_beta.save(out_beta_path, meta={"task": task_name, "kind": "beta", **beta_fit})
    return {
        "queries": len(labels),
        "train_accuracy": res.train_accuracy,
        "val_accuracy": res.val_accuracy,
        "n_val": res.n_val,
        "train_loss": res.train_loss,
        **reward_sign_stats(model, rollouts),
        **{f"beta_refit_{k}": v for k, v in beta_fit.items()},
        **audit,
        "audit_seconds": audit_seconds,
    }


def refit_baseline_reward(
    params: Params, rt: ResolvedTask, seed: int, rollouts: Rollouts, baseline_dir: Path
) -> tuple[RewardEnsemble, dict[str, float]]:
    """R^_beta on ``beta_refit_queries`` queries of ``rollouts`` labelled by the 0%-error
    heuristic on R_beta: the baseline stage's, warm-start refitted (``estimated``; none: as it
    is), or, with ``task.<name>.baseline_reward: env`` (train_baseline fits none), a new model
    seeded with ``seed`` as train_baseline's would be, fitted on them from scratch."""
    rm = params.reward_model
    fresh = rt.cfg.baseline_reward == "env"
    if fresh:
        model = new_model(params, rt, seed)
    else:
        model = load_reward(baseline_dir / REWARD_BETA_FILE, rt)
    if rm.beta_refit_queries == 0:  # params validation: only with ``estimated``
        return model, {}
    q = params.queries
    learner = PreferenceLearner(
        model,
        oracle_for(rt, params, baseline=True),
        rm,
        rt.cfg.segment_length,
        end_fraction=q.end_fraction,
        tail_fraction=q.tail_fraction,
        pairing=q.pairing,
        episode_uniform=q.episode_uniform,
    )
    rng = np.random.default_rng([rm.seed + seed, 1])
    learner.query(rollouts, rm.beta_refit_queries, rng)
    res = learner.fit(rng, rm.epochs, normalize=fresh, step=0)
    return model, {"queries": rm.beta_refit_queries, "val_accuracy": res.val_accuracy}


def audit_rewards(
    params: Params,
    rt: ResolvedTask,
    seed: int,
    baseline_dir: Path,
    r_human: RewardFn,
    r_beta: RewardFn,
    human_model: RewardEnsemble | None = None,
) -> dict[str, Any]:
    """The audit (:mod:`prefpipe.audit`) of R^_H against the oracle's R_H and of R^_beta
    against the env reward, on held-out episodes of a random policy, pi_beta and pi_beta with
    sampled actions (which ends in crashes and falls more often); with ``human_model`` (R^_H's
    ensemble) also its agreement with the error-free oracle on ``audit.pairs`` segment pairs of
    those episodes, drawn as the queries are."""
    task, cfg = rt.task, rt.cfg
    a = params.audit
    start = a.seed + 1000 * seed
    episodes = {
        "random": run_policy_batch(task, cfg, None, a.episodes, start, deterministic=False),
        "pi_beta": run_policy_batch(task, cfg, baseline_dir, a.episodes, start, deterministic=True),
        "pi_beta_sampled": run_policy_batch(
            task, cfg, baseline_dir, a.episodes, start, deterministic=False
        ),
    }
    limit = rt.horizon
    human = audit_reward(
        task,
        r_human,
        lambda ep: episode_returns(task, ep, cfg.preference_weight)["oracle_return"],
        episodes,
        limit,
    )
    beta = audit_reward(
        task,
        r_beta,
        lambda ep: float(ep.env_reward.sum()),
        episodes,
        limit,
    )
    if human_model is not None and a.pairs:
        held_out = Rollouts.from_episodes(
            [ep for eps in episodes.values() for ep in eps], task.feature_names
        )
        q = params.queries

        human |= preference_agreement(
            lambda seg: distinct_step_returns(human_model, seg),
            heuristic_for(rt),
            held_out,
            cfg.segment_length,
            a.pairs,
            np.random.default_rng([start, 2]),
            q.end_fraction,
            q.pairing,
            q.episode_uniform,
        )
    return {
        **{f"audit_human_{k}": v for k, v in human.items()},
        **{f"audit_beta_{k}": v for k, v in beta.items()},
    }


def reward_sign_stats(model: RewardEnsemble, rollouts: Rollouts) -> dict[str, float]:
    """How a learned reward would pay living on vs. ending an episode.

    The per-step mean of R^ on real steps against its mean on the absorbing states of the
    terminated episodes: PPO compares living on (the first) with ending the episode and earning
    the second until the time limit.
    """
    fn = LearnedReward(model)
    r = fn(rollouts.obs, rollouts.act, rollouts.env_reward)
    out = {"reward_mean": float(r.mean()), "reward_positive_share": float((r > 0).mean())}
    if rollouts.terminated.any():
        out["absorbing_reward_mean"] = float(
            fn.absorbing(rollouts.terminal_obs[rollouts.terminated]).mean()
        )
    return out
