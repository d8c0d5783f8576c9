"""Step 2 (sample_rollouts): episodes of a saved policy with the features oracle and metric need."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from prefpipe.config import Params, TaskConfig
from prefpipe.data import Episode, Rollouts
from prefpipe.policy_io import load_policy
from prefpipe.tasks import Task, get_task
from prefpipe.training import make_venv, set_single_thread


def run_policy(
    task: Task,
    cfg: TaskConfig,
    policy_dir: Path | None,
    episodes: int,
    seed: int,
    deterministic: bool,
) -> list[Episode]:
    """Episodes of a saved policy (``policy_dir`` None: uniformly random actions), one env,
    episode i reset with seed ``seed + i``."""
    set_single_thread()
    venv, rec = make_venv(task, cfg, n_envs=1)
    if policy_dir is None:
        space = venv.action_space
        space.seed(seed)

        def act(obs: np.ndarray) -> np.ndarray:
            return np.asarray([space.sample()])
    else:
        model = load_policy(policy_dir, venv, training=False)

        def act(obs: np.ndarray) -> np.ndarray:
            return model.predict(obs, deterministic=deterministic)[0]

    out: list[Episode] = []
    for i in range(episodes):
        venv.seed(seed + i)
        obs = venv.reset()
        finished = len(rec.curve)  # grows by one per episode (rec.episodes is bounded)
        while len(rec.curve) == finished:
            obs, _, _, _ = venv.step(act(np.asarray(obs)))
        out.append(rec.episodes[-1])
    venv.close()
    return out


def sample_rollouts(
    params: Params, task_name: str, policy_dir: Path, out_path: Path
) -> dict[str, Any]:
    """Step 2: a dataset of pi_beta's episodes with the features oracle and metric need."""
    task = get_task(task_name)
    cfg = params.task_config(task_name)
    r = params.rollouts
    eps = run_policy(task, cfg, policy_dir, r.episodes, r.seed, r.deterministic)
    rollouts = Rollouts.from_episodes(eps, task.feature_names)
    rollouts.save(out_path)
    return {
        "episodes": rollouts.n_episodes,
        "steps": len(rollouts.env_reward),
        "mean_length": float(rollouts.length.mean()),
        "terminated": float(rollouts.terminated.mean()),
    }
