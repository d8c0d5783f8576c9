"""Shared fixtures: tiny params, tiny rollouts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prefpipe.config import Params, RewardModelConfig, TaskConfig, params_from_dict
from prefpipe.data import Episode, Rollouts
from prefpipe.profiles import compose, profile_params

ROOT = Path(__file__).resolve().parents[1]


def smoke_config() -> dict:
    """The full params of the smoke profile: profiles/smoke.yaml composed over params.yaml."""
    return profile_params(ROOT / "params.yaml", ROOT / "profiles" / "smoke.yaml")


def smoke_task_config(task: str = "lunar", *, ppo: dict | None = None, **fields) -> TaskConfig:
    """The smoke profile's settings of ``task``, with ``ppo`` keys and other fields replaced
    (every key is required, so tests start from a whole profile and change what they test)."""
    return TaskConfig(**compose(smoke_config()["task"][task], {"ppo": ppo or {}, **fields}))


def smoke_reward_model_config(**fields) -> RewardModelConfig:
    """The smoke profile's reward-model settings with ``fields`` replaced."""
    return RewardModelConfig(**compose(smoke_config()["reward_model"], fields))


@pytest.fixture
def smoke_dict() -> dict:
    return smoke_config()


@pytest.fixture
def smoke_params(smoke_dict: dict) -> Params:
    return params_from_dict(smoke_dict)


def make_rollouts(
    rng: np.random.Generator,
    lengths=(30, 12, 25),
    terminated=(True, False, True),
    obs_dim: int = 3,
    act_dim: int = 2,
    n_feat: int = 2,
) -> Rollouts:
    eps = [
        Episode(
            obs=rng.normal(size=(n, obs_dim)).astype(np.float32),
            act=rng.normal(size=(n, act_dim)).astype(np.float32),
            env_reward=rng.normal(size=n).astype(np.float32),
            features=rng.normal(size=(n, n_feat)).astype(np.float32),
            terminated=t,
            terminal_obs=rng.normal(size=obs_dim).astype(np.float32) if t else None,
        )
        for n, t in zip(lengths, terminated, strict=True)
    ]
    return Rollouts.from_episodes(eps, [f"f{i}" for i in range(n_feat)])


@pytest.fixture
def rollouts() -> Rollouts:
    return make_rollouts(np.random.default_rng(0))
