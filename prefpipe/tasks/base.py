"""The task plug-in point: what the pipeline needs to know about one environment.

A task names a Gymnasium id, the per-step features its oracle and metric read, the oracle's extra
preference term R_p, the Table I metric, and how to draw a step for a Rerun recording. To add a
task, write one module in :mod:`prefpipe.tasks` that defines ``TASK = MyTask()`` and add a
``task.<name>`` entry to ``params.yaml``; the pipeline itself does not change.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

if TYPE_CHECKING:
    from prefpipe.shapes import Shape


class Task(abc.ABC):
    """One environment plus the oracle's preference and the paper's metric for it."""

    name: str
    """Name used in params.yaml and in every artifact path."""
    env_id: str
    """Gymnasium id passed to ``gymnasium.make``."""
    env_kwargs: Mapping[str, Any] = {}
    """Keyword arguments for ``gymnasium.make``; ``task.<name>.env_kwargs`` in params adds to it."""
    feature_names: tuple[str, ...]
    """Names of the per-step features returned by :meth:`features`."""
    metric_name: str
    """Human-readable name of the Table I metric."""
    metric_unit: str = ""

    def make_env(self, env_kwargs: Mapping[str, Any] | None = None, **make_kwargs: Any) -> gym.Env:
        """Builds one environment instance."""
        self.register()
        return gym.make(self.env_id, **{**self.env_kwargs, **(env_kwargs or {})}, **make_kwargs)

    def register(self) -> None:  # noqa: B027 - optional hook, empty by default
        """Registers the env id with Gymnasium, for tasks whose env lives in this package."""

    @abc.abstractmethod
    def features(self, obs: np.ndarray, infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """Per-step features of a batch of steps.

        Args:
            obs: observations the policy acted on, shape ``[B, obs_dim]``.
            infos: the ``info`` dicts returned by those steps, length ``B``.

        Returns:
            float32 array ``[B, len(feature_names)]``.
        """

    @abc.abstractmethod
    def preference_reward(self, features: np.ndarray) -> np.ndarray:
        """The oracle's preference term R_p per step; ``[..., F] -> [...]``."""

    @abc.abstractmethod
    def metric(self, features: np.ndarray) -> float:
        """The Table I metric over a set of steps ``[N, F]`` (pooled across episodes)."""

    def episode_stats(
        self, features: np.ndarray, env_rewards: np.ndarray, terminated: bool
    ) -> dict[str, float]:
        """Per-episode outcome statistics (success, crash, ...); averaged in evaluation."""
        return {"length": float(len(env_rewards))}

    def draw(self, features: np.ndarray) -> dict[str, np.ndarray]:
        """2D geometry of one episode for Rerun: named ``[T, 2]`` point tracks."""
        return {}

    def draw_static(self, env: gym.Env) -> dict[str, Shape]:
        """Scene geometry that stays fixed through an episode (terrain, walls), for Rerun.

        Called once after ``reset``; ``env`` is the unwrapped env. Shapes come from
        :mod:`prefpipe.recording`.
        """
        return {}

    def draw_step(self, env: gym.Env) -> dict[str, Shape]:
        """Scene geometry of the env's current state (the unwrapped env), for Rerun.

        Each name must keep its shape type across steps. A task that does not override this
        draws no scene: its recordings show the feature tracks of :meth:`draw` instead.
        """
        return {}
