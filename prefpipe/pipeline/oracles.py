"""The synthetic oracles the stages label with, built from params."""

from __future__ import annotations

from prefpipe.config import Params
from prefpipe.oracle import SyntheticOracle
from prefpipe.tasks import Task


def oracle_for(task: Task, params: Params, *, baseline: bool) -> SyntheticOracle:
    """The 0%-error heuristic on R_beta (``baseline``) or the simulated human on R_H."""
    cfg = params.task_config(task.name)
    if baseline:
        return SyntheticOracle(task, preference_weight=0.0, error_rate=0.0, tie_threshold=0.0)
    return SyntheticOracle(
        task,
        preference_weight=cfg.preference_weight,
        error_rate=params.label.error_rate,
        tie_threshold=cfg.tie_threshold,
    )
