"""Typed, validated view of ``params.yaml``.

One frozen pydantic model per params section (:mod:`prefpipe.config_sections`, all re-exported
here). Every key that ``params.yaml`` holds is required (a key deleted from the file is an error
naming it, never a silent default), unknown keys and wrong types are refused, every float must be
finite, and each section runs its range checks. Any failure is one :class:`ParamsError` line,
``<file>: <dotted.key> = <value>: <why>``, raised before any stage does work. Profiles (overlays
on this file) are in :mod:`prefpipe.profiles`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Self

from pydantic import BeforeValidator, ValidationError, model_validator

from prefpipe.config_sections import (
    AuditConfig,
    BaselineConfig,
    EvaluateConfig,
    HumanConfig,
    LabelConfig,
    OnlineConfig,
    PPOConfig,
    QueriesConfig,
    ReportConfig,
    RewardModelConfig,
    RolloutsConfig,
    ScratchConfig,
    SweepConfig,
    TaskConfig,
    TeacherConfig,
)
from prefpipe.validation import (
    NO_VALUE,
    UNIT,
    ParamsError,
    Section,
    Seq,
    check,
    omega_part,
    one_line,
    read_yaml_mapping,
)

__all__ = [
    "AuditConfig",
    "BaselineConfig",
    "EvaluateConfig",
    "HumanConfig",
    "LabelConfig",
    "Omega",
    "OnlineConfig",
    "PPOConfig",
    "Params",
    "ParamsError",
    "QueriesConfig",
    "ReportConfig",
    "RewardModelConfig",
    "RolloutsConfig",
    "ScratchConfig",
    "SweepConfig",
    "TaskConfig",
    "TeacherConfig",
    "load_params",
    "params_from_dict",
]


# --- Omega and the whole file --------------------------------------------------------------


OmegaPart = Annotated[float, BeforeValidator(omega_part), UNIT]


class Omega(Section):
    """An objective preference (Omega_beta, Omega_H) with Omega_beta + Omega_H = 1."""

    beta: OmegaPart
    human: OmegaPart

    @classmethod
    def from_human(cls, human: float) -> Omega:
        """(1 - Omega_H, Omega_H); params list the Omega_H values only."""
        return cls(beta=round(1.0 - human, 12), human=human)

    @model_validator(mode="after")
    def _sums_to_one(self) -> Self:
        b, h = self.beta, self.human
        why = f"Omega_beta + Omega_H must be 1 (got beta={b}, human={h})"
        check(abs(b + h - 1) < 1e-6, "beta + human", b + h, why)
        return self


class Params(Section):
    """The whole of ``params.yaml``."""

    profile: str
    tasks: Seq[str]
    seeds: Seq[int]
    omegas: Seq[OmegaPart]
    """The Omega_H values of the sweep; Omega_beta = 1 - Omega_H."""
    task: dict[str, TaskConfig]
    baseline: BaselineConfig
    scratch: ScratchConfig
    reward_model: RewardModelConfig
    rollouts: RolloutsConfig
    queries: QueriesConfig
    label: LabelConfig
    sweep: SweepConfig
    human: HumanConfig
    evaluate: EvaluateConfig
    audit: AuditConfig
    report: ReportConfig

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        from prefpipe.tasks import available_tasks

        check(len(self.tasks) >= 1, "tasks", list(self.tasks), "list at least one task")
        check(len(self.seeds) >= 1, "seeds", list(self.seeds), "list at least one seed")
        check(len(self.omegas) >= 1, "omegas", [], "list at least one Omega")
        known = available_tasks()
        unknown = f"unknown task; available: {', '.join(sorted(known))}"
        for name in self.tasks:
            check(name in known, "tasks", name, unknown)
            check(name in self.task, f"task.{name}", NO_VALUE, "missing settings for a listed task")
        scratch = list(self.scratch.tasks)
        check(len(set(scratch)) == len(scratch), "scratch.tasks", scratch, "list each task once")
        why = f"must be one of tasks ({', '.join(self.tasks)})"
        for name in scratch:
            check(name in known, "scratch.tasks", name, unknown)
            check(name in self.tasks, "scratch.tasks", name, why)
        seeds = list(self.seeds)
        check(len(set(seeds)) == len(seeds), "seeds", seeds, "seeds must be distinct")
        rounds = list(self.human.render_rounds)
        for r in rounds:
            why = f"round {r} does not exist (queries.rounds = {self.queries.rounds})"
            check(r < self.queries.rounds, "human.render_rounds", rounds, why)
        humans = list(self.omegas)
        why = "each Omega must be listed once (Omega_H values must be distinct)"
        check(len(set(humans)) == len(humans), "omegas", humans, why)
        why = f"must be one of seeds ({seeds}): people label that seed's queries"
        check(self.human.seed in seeds, "human.seed", self.human.seed, why)
        for name in self.tasks:
            if self.task[name].baseline_reward == "env":
                why = f"must be >= 1: task.{name}.baseline_reward env fits R^_beta in fit_reward"
                n = self.reward_model.beta_refit_queries
                check(n >= 1, "reward_model.beta_refit_queries", n, why)
        return self

    @property
    def omega_pairs(self) -> tuple[Omega, ...]:
        """The sweep's Omegas as (Omega_beta, Omega_H) pairs, in params order."""
        return tuple(Omega.from_human(h) for h in self.omegas)

    def task_config(self, name: str) -> TaskConfig:
        """Settings of one task, with a clear error for a task missing from params."""
        if name not in self.task:
            raise ParamsError(f"task.{name}: no settings for this task in params")
        return self.task[name]


# --- Loading -------------------------------------------------------------------------------


def params_from_dict(data: Mapping[str, Any], source: str = "params.yaml") -> Params:
    """Builds and validates :class:`Params` from a parsed YAML mapping."""
    try:
        return Params.model_validate(data)
    except ValidationError as err:
        raise ParamsError(f"{source}: {one_line(err)}") from None


def load_params(path: Path | str = "params.yaml") -> Params:
    """Reads and validates a params file.

    Raises:
        ParamsError: naming the file, the dotted key and the bad value.
    """
    path = Path(path)
    return params_from_dict(read_yaml_mapping(path), str(path))
