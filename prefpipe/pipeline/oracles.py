"""The synthetic oracles and simulated teachers the stages label with, built from params."""

from __future__ import annotations

from prefpipe.config import Params, TeacherConfig
from prefpipe.data import Rollouts
from prefpipe.oracle import PreferenceSource
from prefpipe.tasks import Task
from prefpipe.teachers import Teacher, return_margin


def teacher_from(task: Task, params: Params, name: str, margin: float) -> Teacher:
    """Teacher ``label.teachers.<name>``, its thresholds scaled by the return ``margin``."""
    cfg = params.task_config(task.name)
    t: TeacherConfig = params.label.teachers[name]
    return Teacher(
        task,
        preference_weight=cfg.preference_weight,
        beta=t.beta,
        gamma=t.gamma,
        mistake=t.mistake,
        skip_threshold=t.skip * margin if t.skip > 0 else float("-inf"),
        equal_threshold=cfg.tie_threshold if t.equal is None else t.equal * abs(margin),
        name=name,
    )


def teachers_for(task: Task, params: Params, rollouts: Rollouts) -> dict[str, Teacher]:
    """Every teacher of ``label.teachers``, in params order, with the margin of ``rollouts``."""
    cfg = params.task_config(task.name)
    margin = return_margin(rollouts, task, cfg.preference_weight, cfg.segment_length)
    return {name: teacher_from(task, params, name, margin) for name in params.label.teachers}


def heuristic_for(task: Task, params: Params) -> Teacher:
    """The error-free R_H oracle (with the task's ties) that teachers and people are compared
    with."""
    cfg = params.task_config(task.name)
    return Teacher.oracle(task, cfg.preference_weight, 0.0, cfg.tie_threshold, name="heuristic")


def oracle_for(
    task: Task, params: Params, *, baseline: bool, rollouts: Rollouts | None = None
) -> PreferenceSource:
    """The 0%-error heuristic on R_beta (``baseline``), or the simulated human on R_H: teacher
    ``label.teacher``, its thresholds scaled by the return margin of ``rollouts`` (required
    then)."""
    if baseline:
        return Teacher.oracle(task, 0.0, name="baseline heuristic")
    if rollouts is None:
        raise ValueError("oracle_for(baseline=False) needs the rollouts for the teacher's margin")
    cfg = params.task_config(task.name)
    margin = return_margin(rollouts, task, cfg.preference_weight, cfg.segment_length)
    return teacher_from(task, params, params.label.teacher, margin)
