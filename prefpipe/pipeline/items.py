"""A pipeline item: its task resolved once from params, and a sweep / evaluate matrix item (one
task, one Omega, one seed)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from prefpipe.config import Omega, Params, ParamsError, TaskConfig
from prefpipe.data import reward_input_dim
from prefpipe.tasks import Task, get_task


@dataclass(frozen=True)
class ResolvedTask:
    """One task as an item's path uses it: the plug-in and its ``task.<name>`` settings, looked
    up once where a stage's library entry point starts and passed down from there. What their
    env says (:attr:`input_dim`, :attr:`horizon`) is read from one env, on first use."""

    task: Task
    cfg: TaskConfig

    @property
    def name(self) -> str:
        return self.task.name

    @cached_property
    def _env_spec(self) -> tuple[int, int | None]:
        env = self.task.make_env(self.cfg.env_kwargs)
        try:
            obs_dim = int(np.prod(env.observation_space.shape or ()))
            act_dim = int(np.prod(env.action_space.shape or ()))
            limit = env.spec.max_episode_steps if env.spec else None
        finally:
            env.close()
        return reward_input_dim(obs_dim, act_dim), limit

    @property
    def input_dim(self) -> int:
        """Width of a reward model's input: observation, action, absorbing flag."""
        return self._env_spec[0]

    @property
    def horizon(self) -> int | None:
        """The env's time limit (``max_episode_steps``), if it has one."""
        return self._env_spec[1]


def resolve_task(params: Params, name: str) -> ResolvedTask:
    """Task ``name`` with its settings (an unknown task, or one missing from params, is an
    error here, before any work)."""
    return ResolvedTask(get_task(name), params.task_config(name))


@dataclass(frozen=True)
class SweepItem:
    """A policy to train or evaluate; ``omega`` None is pi_beta itself."""

    task: str
    omega: Omega | None
    seed: int

    @property
    def name(self) -> str:
        return item_name(self.task, self.seed, self.omega)


def omega_of(omega_human: float) -> Omega:
    """Omega = (1 - Omega_H, Omega_H), validated (Omega_H in [0, 1])."""
    if not 0.0 <= omega_human <= 1.0:
        raise ParamsError(f"--omega-human = {omega_human}: must be in [0, 1]")
    try:
        return Omega.from_human(omega_human)
    except ParamsError as err:
        raise ParamsError(f"--omega-human: {err}") from None


def sweep_item(task: str, omega_human: float, seed: int) -> SweepItem:
    """A validated sweep item from CLI values."""
    return SweepItem(task, omega_of(omega_human), seed)


def item_name(task: str, seed: int, omega: Omega | None = None) -> str:
    """The item's name as DVC gives it and as its paths use it: ``<task>-<seed>`` upstream,
    ``<task>-<Omega_H>-<seed>`` for sweep and evaluate items (Omega_H as written in params)."""
    return f"{task}-{seed}" if omega is None else f"{task}-{omega.human}-{seed}"


def label_source(params: Params, rt: ResolvedTask, seed: int) -> str:
    """Who labels the task's queries at run seed ``seed``: its ``label_source``, but people only
    ever label the queries of ``human.seed`` (the others keep the oracle)."""
    return rt.cfg.label_source if seed == params.human.seed else "oracle"
