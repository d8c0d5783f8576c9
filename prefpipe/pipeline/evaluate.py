"""Step 7 (evaluate): fixed-seed episodes of one policy; true, oracle and learned returns."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from prefpipe.config import Params
from prefpipe.filmstrip import render_filmstrip
from prefpipe.pipeline.items import SweepItem, resolve_task
from prefpipe.pipeline.models import learned_reward_fn, load_reward
from prefpipe.pipeline.rollouts import run_policy
from prefpipe.recording import record_episodes
from prefpipe.wrappers import LearnedReward, episode_returns, fixed_horizon_return


def evaluate_policy(
    params: Params,
    item: SweepItem,
    policy_dir: Path,
    reward_human: Path,
    reward_beta: Path,
    recording_path: Path | None,
    filmstrip_path: Path | None = None,
    clip_path: Path | None = None,
) -> dict[str, Any]:
    """Step 7: fixed-seed episodes; true, oracle and learned returns, the metric, outcomes.

    ``item.omega`` None evaluates pi_beta itself (``policy_dir`` is then the baseline folder).
    The first episode also becomes a filmstrip (every ``filmstrip_every``-th frame) and a clip.
    """
    rt = resolve_task(params, item.task)
    task, cfg = rt.task, rt.cfg
    ev = params.evaluate
    eps = run_policy(task, cfg, policy_dir, ev.episodes, ev.seed, ev.deterministic)
    # The Pareto view needs one yardstick for every policy: the fit_reward stage's R^_H (each
    # sweep item refits its own copy online, which would make J_H incomparable across Omegas).
    r_human = LearnedReward(load_reward(reward_human, rt))
    r_beta = learned_reward_fn(rt, reward_beta)
    limit = rt.horizon
    per_ep = []
    learned: list[dict[str, np.ndarray]] = []
    for ep in eps:
        row = episode_returns(task, ep, cfg.preference_weight)
        series = {}
        for name, fn in (("learned_human", r_human), ("learned_baseline", r_beta)):
            series[f"{name}_reward"] = fn(ep.obs, ep.act, ep.env_reward)
            row[f"{name}_return"] = fixed_horizon_return(fn, ep, limit)
        learned.append(series)
        per_ep.append(row)
    df = pd.DataFrame(per_ep)
    result: dict[str, Any] = {f"{c}_mean": float(df[c].mean()) for c in df.columns}
    result.update(
        {f"{c}_std": float(df[c].std(ddof=0)) for c in ("env_return", "oracle_return", "metric")}
    )
    # The metric pooled over all evaluation steps, as the paper's ratio of time steps.
    result["metric"] = task.metric(np.concatenate([ep.features for ep in eps]))
    result["episodes"] = len(eps)
    result["seed"] = item.seed
    result["policy"] = "pi_beta" if item.omega is None else "omega"
    if item.omega is not None:
        result["omega_beta"], result["omega_human"] = item.omega.beta, item.omega.human
    if filmstrip_path is not None and clip_path is not None:  # the paper's Figs. 4-5
        render_filmstrip(
            task, eps[0], ev.seed, cfg.env_kwargs, cfg.filmstrip_every, filmstrip_path, clip_path
        )
    if recording_path is not None:  # every evaluated episode, replayed into a full scene
        record_episodes(
            task,
            eps,
            recording_path,
            item.name,
            learned,
            env_seeds=[ev.seed + i for i in range(len(eps))],
            env_kwargs=cfg.env_kwargs,
        )
    return result
