"""Reward models as the stages build and load them from params."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prefpipe.config import Params, TaskConfig
from prefpipe.data import reward_input_dim
from prefpipe.reward_model import RewardEnsemble
from prefpipe.tasks import Task, get_task
from prefpipe.wrappers import LearnedReward, RewardFn

REWARD_BETA_FILE = "reward_beta.pt"
"""In a baseline folder: the tanh baseline reward model R^_beta."""


def new_model(params: Params, cfg: TaskConfig, input_dim: int, seed: int) -> RewardEnsemble:
    """A new reward ensemble for a task (``reward_model.ending``: its ending counts as one
    segment of ``cfg.segment_length`` steps, or per absorbing step)."""
    rm = params.reward_model
    ending = cfg.segment_length if rm.ending == "transition" else 0
    return RewardEnsemble(input_dim, rm.hidden, rm.ensemble_size, seed=seed, ending_steps=ending)


def input_dim(task: Task, cfg: TaskConfig) -> int:
    """Width of a reward model's input for ``task``: observation, action, absorbing flag."""
    env = task.make_env(cfg.env_kwargs)
    try:
        obs_dim = int(np.prod(env.observation_space.shape or ()))
        act_dim = int(np.prod(env.action_space.shape or ()))
    finally:
        env.close()
    return reward_input_dim(obs_dim, act_dim)


def horizon(task: Task, cfg: TaskConfig) -> int | None:
    """The env's time limit (``max_episode_steps``), if it has one."""
    env = task.make_env(cfg.env_kwargs)
    try:
        return env.spec.max_episode_steps if env.spec else None
    finally:
        env.close()


def load_reward(path: Path, params: Params, task_name: str) -> RewardEnsemble:
    """A saved reward ensemble, checked against ``task_name``'s input width."""
    task = get_task(task_name)
    return RewardEnsemble.load(path, input_dim(task, params.task_config(task_name)))


def learned_reward_fn(
    params: Params, task_name: str, path: Path, bfloat16: bool = False
) -> RewardFn:
    """A saved tanh reward model as a reward function (see :class:`LearnedReward`)."""
    return LearnedReward(load_reward(path, params, task_name), bfloat16=bfloat16)
