"""A sweep / evaluate matrix item: one task, one Omega, one seed."""

from __future__ import annotations

from dataclasses import dataclass

from prefpipe.config import Omega, Params, ParamsError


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


def label_source(params: Params, task: str, seed: int) -> str:
    """Who labels ``task``'s queries at run seed ``seed``: its ``label_source``, but people only
    ever label the queries of ``human.seed`` (the others keep the oracle)."""
    return params.task_config(task).label_source if seed == params.human.seed else "oracle"
