"""The task plug-in point: what the pipeline needs to know about one environment.

A task names a Gymnasium id, the per-step features its oracle and metric read, the oracle's extra
preference term R_p, the Table I metric, its outcome rates, its acceptance thresholds, and how to
draw a step for a Rerun recording. To add a task, write one module in :mod:`prefpipe.tasks` that
defines ``TASK = MyTask()`` and add a ``task.<name>`` entry to ``params.yaml``; the pipeline
itself does not change.

What the report and the checks read of a task's evaluation: ``metric`` (:meth:`Task.metric`),
``env_return_mean``, and ``<key>_mean`` for each key of :meth:`Task.episode_stats` (its mean over
the evaluation's episodes). Of those keys, the outcome rates (1.0 or 0.0 per episode) that
:attr:`Task.outcomes` names are Table I's rows, and the default thresholds
(:func:`default_thresholds`) bound ``success`` (may not fall), ``crash`` and ``collision`` (may
not rise) against pi_beta; ``timeout`` and any other key are shown, never bounded, unless the
task's own :attr:`Task.thresholds` bound them.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np

if TYPE_CHECKING:
    from prefpipe.shapes import Shape


Kind = Literal["min", "max", "min_vs_base", "max_vs_base", "min_ratio"]


@dataclass(frozen=True)
class Bound:
    """One bound on an evaluation key (``<key>`` of evaluate's JSON, a mean over episodes).

    ``min`` / ``max``: value >= / <= ``limit``. ``min_vs_base`` / ``max_vs_base``: value >= base -
    ``limit`` / <= base + ``limit``, base being pi_beta's. ``min_ratio``: value >= ``limit`` x
    base, written base - (1 - limit) |base| so that a negative base still asks for "not much
    worse".
    """

    key: str
    kind: Kind
    limit: float

    def bound(self, base: float | None) -> float:
        if self.kind in ("min", "max"):
            return self.limit
        if base is None:
            raise ValueError(f"{self.key}: a bound relative to pi_beta needs pi_beta's value")
        if self.kind == "min_vs_base":
            return base - self.limit
        if self.kind == "max_vs_base":
            return base + self.limit
        return base - (1 - self.limit) * abs(base)

    def ok(self, value: float, base: float | None) -> bool:
        b = self.bound(base)
        return value <= b if self.kind.startswith("max") else value >= b


@dataclass(frozen=True)
class TaskThresholds:
    """The acceptance thresholds of one task (rates are fractions: 10 points is 0.10), read by
    :mod:`prefpipe.checks`; check (n) is the check of that number there."""

    effect_abs: float | None = None
    """(1) mean D >= this, in the metric's units."""
    effect_rel: float | None = None
    """(1) mean D >= this x the mean metric at Omega_H = 0."""
    kept: tuple[Bound, ...] = ()
    """(3) bounds at every Omega, against pi_beta."""
    competent: tuple[Bound, ...] = ()
    """(5) bounds on pi_beta's own evaluation; with none of (5)'s fields set, (5) is undecided."""
    baseline_reward: str | None = None
    """(5) the reward pi_beta must be trained on (``estimated``: R^_beta), if any."""
    max_baseline_queries: int | None = None
    """(5) most oracle queries pi_beta's R^_beta may use."""
    competent_each: tuple[Bound, ...] = ()
    """(5) bounds on each seed's pi_beta on its own (the mean's bounds are ``competent``)."""
    collapse: tuple[Bound, ...] = ()
    """(6) bounds at every seed and every Omega on its own, against that seed's pi_beta."""


GOOD_OUTCOMES = ("success",)
"""Outcome rates the default thresholds keep from falling below pi_beta's."""
BAD_OUTCOMES = ("crash", "collision")
"""Outcome rates the default thresholds keep from rising above pi_beta's."""


def default_thresholds(outcomes: Sequence[str]) -> TaskThresholds:
    """Thresholds that any task can be judged by, from the outcome keys it declares.

    (1) mean D >= 10% of |metric(0)| (hopper asks 9.8%, social navigation 18.9%: half the
    paper's gains); (3) on the mean over seeds, at most 10 points fewer successes and 10 more
    crashes and collisions than pi_beta, and 80% of its env return; (5) no competence bar, so
    undecided: what "does its task" means is the task's to say; (6) at each seed and Omega, at
    most 20 points off pi_beta's outcome rates and half its env return.
    """
    kept: list[Bound] = []
    collapse: list[Bound] = []
    for key in outcomes:
        if key in GOOD_OUTCOMES:
            kept.append(Bound(f"{key}_mean", "min_vs_base", 0.10))
            collapse.append(Bound(f"{key}_mean", "min_vs_base", 0.20))
        elif key in BAD_OUTCOMES:
            kept.append(Bound(f"{key}_mean", "max_vs_base", 0.10))
            collapse.append(Bound(f"{key}_mean", "max_vs_base", 0.20))
    kept.append(Bound("env_return_mean", "min_ratio", 0.8))
    collapse.append(Bound("env_return_mean", "min_ratio", 0.5))
    return TaskThresholds(effect_rel=0.10, kept=tuple(kept), collapse=tuple(collapse))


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
    outcomes: Mapping[str, str] = {}
    """Outcome rates that :meth:`episode_stats` returns (keys), each with its row name in Table
    I, in the table's order: hopper's ``{"crash": "falls"}``. The default :attr:`thresholds`
    bound the ``success``, ``crash`` and ``collision`` among them. Empty: Table I shows those of
    ``success``, ``crash``, ``timeout``, ``collision`` that the evaluation recorded, unbounded."""

    @property
    def thresholds(self) -> TaskThresholds:
        """The task's acceptance thresholds (:mod:`prefpipe.checks`); a task sets its own as a
        class attribute. Default: :func:`default_thresholds` of :attr:`outcomes`."""
        return default_thresholds(tuple(self.outcomes))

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
        """Per-episode statistics, averaged over the evaluation's episodes into ``<key>_mean``.

        Keys the report and checks read where a task returns them: the outcome rates
        ``success``, ``crash``, ``timeout``, ``collision`` (1.0 or 0.0; see :attr:`outcomes`);
        any key a task's :attr:`thresholds` bound (hopper's ``distance``). ``length`` is
        always returned.
        """
        return {"length": float(len(env_rewards))}

    def draw(self, features: np.ndarray) -> dict[str, np.ndarray]:
        """2D geometry of one episode for Rerun: named ``[T, 2]`` point tracks."""
        return {}

    def draw_static(self, env: gym.Env) -> dict[str, Shape]:
        """Scene geometry that stays fixed through an episode (terrain, walls), for Rerun.

        Called once after ``reset``; ``env`` is the unwrapped env. Shapes come from
        :mod:`prefpipe.shapes`.
        """
        return {}

    def draw_step(self, env: gym.Env) -> dict[str, Shape]:
        """Scene geometry of the env's current state (the unwrapped env), for Rerun.

        Each name must keep its shape type across steps. A task that does not override this
        draws no scene: its recordings show the feature tracks of :meth:`draw` instead.
        """
        return {}
