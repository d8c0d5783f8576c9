"""The learned-reward audit: would this reward teach the wrong thing? Seen before training on it.

Two figures per learned reward (R^_beta or R^_H), from episodes of several policies:
- its value on the absorbing state after each kind of ending (``crash``, ``success`` = landing /
  reaching the goals, ``collision``...): with the fixed-horizon view PPO trains in, a positive
  absorbing value pays for ending early, so a crash that scores above living on is a warning;
- its rank agreement (Kendall tau) with the true reward it stands for, per policy and pooled,
  over whole episodes in the same fixed-horizon view (so ending early counts as it does in PPO).

And for R^_H, whether it learned the preference at all (:func:`preference_agreement`): on fresh
segment pairs of the held-out episodes, how often it orders them as the error-free oracle on R_H
does, overall and on the pairs the preference decides (R_beta alone would answer the other way).
Chance is 0.5 there; a reward near it follows R_beta and will not move the policy towards R_p.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np
from scipy.stats import kendalltau

from prefpipe.data import Episode, Rollouts, Segments
from prefpipe.pairs import Pairing, make_queries, query_segments
from prefpipe.tasks import Task
from prefpipe.teachers import Teacher
from prefpipe.wrappers import RewardFn, fixed_horizon_return

ENDINGS = ("success", "crash", "collision")
"""Outcome keys of :meth:`Task.episode_stats` that name how a terminated episode ended."""


def ending(task: Task, ep: Episode) -> str:
    """How ``ep`` ended: one of :data:`ENDINGS`, ``other`` (terminated otherwise) or ``timeout``."""
    if not ep.terminated:
        return "timeout"
    stats = task.episode_stats(ep.features, ep.env_reward, ep.terminated)
    return next((k for k in ENDINGS if stats.get(k) == 1.0), "other")


def audit_reward(
    task: Task,
    fn: RewardFn,
    true_return: Callable[[Episode], float],
    episodes: Mapping[str, Sequence[Episode]],
    horizon: int | None,
) -> dict[str, float | int | None]:
    """Audit figures of the learned reward ``fn`` against ``true_return``.

    Args:
        episodes: held-out episodes per policy name (e.g. ``random``, ``pi_beta``,
            ``pi_beta_noisy``).

    Returns:
        Flat keys: ``absorbing_<ending>`` (mean absorbing reward per step), ``live_reward``
        (mean reward on real steps, for comparison), ``n_<ending>``, ``kendall_<policy>`` and
        ``kendall_all`` (None where fewer than 3 episodes or no spread).
    """
    out: dict[str, float | int | None] = {}
    by_end: dict[str, list[float]] = {}
    live: list[np.ndarray] = []
    learned: dict[str, list[float]] = {}
    truth: dict[str, list[float]] = {}
    for policy, eps in episodes.items():
        for ep in eps:
            live.append(fn(ep.obs, ep.act, ep.env_reward))
            kind = ending(task, ep)
            if ep.terminated and ep.terminal_obs is not None:
                by_end.setdefault(kind, []).append(float(fn.absorbing(ep.terminal_obs[None])[0]))
            learned.setdefault(policy, []).append(fixed_horizon_return(fn, ep, horizon))
            truth.setdefault(policy, []).append(true_return(ep))
    if live:
        out["live_reward"] = float(np.concatenate(live).mean())
    for kind, values in sorted(by_end.items()):
        out[f"absorbing_{kind}"] = float(np.mean(values))
        out[f"n_{kind}"] = len(values)
    for policy in learned:
        out[f"kendall_{policy}"] = _tau(learned[policy], truth[policy])
    out["kendall_all"] = _tau(
        [v for p in learned for v in learned[p]], [v for p in truth for v in truth[p]]
    )
    return out


def _tau(a: Sequence[float], b: Sequence[float]) -> float | None:
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    tau = kendalltau(a, b).statistic
    return None if not np.isfinite(tau) else float(tau)


def preference_agreement(
    returns: Callable[[Segments], np.ndarray],
    heuristic: Teacher,
    rollouts: Rollouts,
    k: int,
    n_pairs: int,
    rng: np.random.Generator,
    end_fraction: float = 0.0,
    pairing: Pairing = "uniform",
    episode_uniform: bool = False,
) -> dict[str, float | int | None]:
    """R^_H's agreement with the error-free oracle on ``n_pairs`` fresh pairs of ``rollouts``.

    Args:
        returns: the learned reward summed over each segment, ``[Q]`` (absorbing steps
            included, as the Bradley-Terry fit sums them).
        heuristic: the error-free oracle on R_H (its ties count as no answer); R_beta's answer
            is the same oracle with preference weight 0.
        k, end_fraction, pairing, episode_uniform: how the pairs are drawn (as the queries are).

    Returns:
        ``pair_accuracy`` over the ``pairs`` strict oracle answers, and ``preference_accuracy``
        over the ``preference_pairs`` among them that R_beta alone answers otherwise (None when
        there are none).
    """
    queries = make_queries(rollouts, k, n_pairs, 1, rng, 0, end_fraction, pairing, episode_uniform)
    a, b = query_segments(rollouts, queries, k)
    clean = heuristic.label(a, b, rng)
    beta_only = replace(heuristic, preference_weight=0.0).label(a, b, rng)
    strict = clean[:, 0] != 0.5
    decided = strict & (beta_only != clean).any(axis=1)
    agree = (returns(a) - returns(b) > 0) == (clean[:, 0] > clean[:, 1])
    return {
        "pair_accuracy": float(agree[strict].mean()) if strict.any() else None,
        "pairs": int(strict.sum()),
        "preference_accuracy": float(agree[decided].mean()) if decided.any() else None,
        "preference_pairs": int(decided.sum()),
    }
