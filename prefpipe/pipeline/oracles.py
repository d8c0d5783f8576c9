"""The synthetic oracles and simulated teachers the stages label with, built from params."""

from __future__ import annotations

from prefpipe.config import Params, TeacherConfig
from prefpipe.data import Rollouts
from prefpipe.oracle import PreferenceSource
from prefpipe.pipeline.items import ResolvedTask
from prefpipe.teachers import Teacher, return_margin


def teacher_from(rt: ResolvedTask, params: Params, name: str, margin: float) -> Teacher:
    """Teacher ``label.teachers.<name>``, its thresholds scaled by the return ``margin``."""
    cfg = rt.cfg
    t: TeacherConfig = params.label.teachers[name]
    return Teacher(
        rt.task,
        preference_weight=cfg.preference_weight,
        beta=t.beta,
        gamma=t.gamma,
        mistake=t.mistake,
        skip_threshold=t.skip * margin if t.skip > 0 else float("-inf"),
        equal_threshold=cfg.tie_threshold if t.equal is None else t.equal * abs(margin),
        name=name,
    )


def teachers_for(rt: ResolvedTask, params: Params, rollouts: Rollouts) -> dict[str, Teacher]:
    """Every teacher of ``label.teachers``, in params order, with the margin of ``rollouts``."""
    margin = return_margin(rollouts, rt.task, rt.cfg.preference_weight, rt.cfg.segment_length)
    return {name: teacher_from(rt, params, name, margin) for name in params.label.teachers}


def heuristic_for(rt: ResolvedTask) -> Teacher:
    """The error-free R_H oracle (with the task's ties) that teachers and people are compared
    with."""
    cfg = rt.cfg
    return Teacher.oracle(rt.task, cfg.preference_weight, 0.0, cfg.tie_threshold, name="heuristic")


def oracle_for(
    rt: ResolvedTask, params: Params, *, baseline: bool, rollouts: Rollouts | None = None
) -> PreferenceSource:
    """The 0%-error heuristic on R_beta (``baseline``), or the simulated human on R_H: teacher
    ``label.teacher``, its thresholds scaled by the return margin of ``rollouts`` (required
    then)."""
    if baseline:
        return Teacher.oracle(rt.task, 0.0, name="baseline heuristic")
    if rollouts is None:
        raise ValueError("oracle_for(baseline=False) needs the rollouts for the teacher's margin")
    margin = return_margin(rollouts, rt.task, rt.cfg.preference_weight, rt.cfg.segment_length)
    return teacher_from(rt, params, params.label.teacher, margin)
