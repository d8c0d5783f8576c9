"""Choosing Omega: the trade-off front between the baseline objective and the preference metric.

For each task, every policy is a point (x, y): x the baseline objective (env return; success for
social navigation), y the task's preference metric, both to be maximised. The front shows each
Omega's mean over seeds with its 95% t-interval (:func:`prefpipe.checks.t_interval`) on both
axes, and which policies no other one beats on both (the non-dominated set, pi_beta included).

The hypervolume sums up one seed's set of Omega policies in one number. Objectives are made
relative to that seed's pi_beta, ``1 + (v - v_beta) / |v_beta|`` (1 is pi_beta's value, 0.9
keeps 90% of it), and the reference point is the origin of those coordinates: keeping none of
pi_beta's baseline objective and none of its metric. pi_beta alone has hypervolume 1, so 1.2
means the Omega set covers 20% more of the plane than pi_beta by itself. A policy at or below
the reference on either objective adds nothing. Non-dominated sets and hypervolumes are
moocore's (``maximise=True``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import moocore
import numpy as np

from prefpipe.checks import Interval, t_interval
from prefpipe.report.inputs import Metrics, TaskInputs

REFERENCE = (0.0, 0.0)
"""The hypervolume's reference point in pi_beta-relative objectives (see the module doc)."""
KEEP_LEVELS = (0.95, 0.90, 0.80)
"""The which-Omega table's rows: the share of pi_beta's baseline objective a user keeps."""


@dataclass(frozen=True)
class Objective:
    """The baseline objective of a task: an evaluate key, shown times ``scale`` in ``unit``."""

    key: str
    name: str
    unit: str = ""
    scale: float = 1.0
    digits: int = 1


BASELINE_OBJECTIVES: dict[str, Objective] = {
    "social_nav": Objective("success_mean", "success", "%", 100.0, 1),
}
"""Tasks whose baseline objective is not the env return (social navigation: reaching goals)."""
ENV_RETURN = Objective("env_return_mean", "env return")


def baseline_objective(task: str) -> Objective:
    """The x axis of ``task``'s front."""
    return BASELINE_OBJECTIVES.get(task, ENV_RETURN)


def nondominated(points: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    """``[N]`` bool: True where no other point is at least as good on both objectives and
    better on one (both maximised). Equal points are all kept."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if not len(p):
        return np.zeros(0, dtype=bool)
    return np.asarray(moocore.is_nondominated(p, maximise=True, keep_weakly=True), dtype=bool)


def relative(value: float, base: float) -> float | None:
    """``value`` relative to pi_beta's ``base``: 1 + (value - base) / |base| (None: base 0)."""
    if base == 0 or not math.isfinite(base) or not math.isfinite(value):
        return None
    return 1.0 + (value - base) / abs(base)


def hypervolume(points: Sequence[Sequence[float]] | np.ndarray) -> float:
    """The area that ``points`` (pi_beta-relative, both maximised) dominate above
    :data:`REFERENCE`; 0 for no point."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if not len(p):
        return 0.0
    return float(moocore.hypervolume(p, ref=list(REFERENCE), maximise=True))


def _get(m: Metrics | None, key: str) -> float | None:
    v = None if m is None else m.get(key)
    if v is None or isinstance(v, bool) or not math.isfinite(float(v)):
        return None
    return float(v)


def _interval(values: Sequence[float | None]) -> dict[str, Any] | None:
    vals = [v for v in values if v is not None]
    if not vals:
        return None
    iv: Interval = t_interval(vals)
    return {"mean": iv.mean, "low": iv.low, "high": iv.high, "n": iv.n}


def task_front(inp: TaskInputs) -> dict[str, Any]:
    """One task's front, hypervolume and which-Omega table.

    Returns:
        ``objective`` (:class:`Objective`), ``points`` (pi_beta first, then each Omega_H:
        ``omega_human`` (None for pi_beta), ``x`` and ``y`` (mean, low, high, n over seeds, or
        None), ``kept`` and ``gain`` (the pi_beta-relative x and y, paired per seed),
        ``nondominated``), ``hv`` (``per_seed``, and mean, low, high, n, or None) and ``which``
        (one row per :data:`KEEP_LEVELS`).
    """
    obj = baseline_objective(inp.task)
    base = inp.per_seed["evaluate_baseline"]
    bx = [_get(m, obj.key) for m in base]
    by = [_get(m, "metric") for m in base]
    cols: list[tuple[float | None, Sequence[Metrics | None]]] = [(None, base)]
    cols += [(h, inp.per_omega["evaluate"][h]) for h in sorted(inp.omegas)]
    points: list[dict[str, Any]] = []
    for h, rows in cols:
        xs = [_get(m, obj.key) for m in rows]
        ys = [_get(m, "metric") for m in rows]
        kept = [_rel(x, b) for x, b in zip(xs, bx, strict=True)]
        gain = [_rel(y, b) for y, b in zip(ys, by, strict=True)]
        points.append(
            {
                "omega_human": h,
                "x": _interval(xs),
                "y": _interval(ys),
                "kept": _interval(kept),
                "gain": _interval(gain),
                "per_seed": [(x, y) for x, y in zip(xs, ys, strict=True)],
                "nondominated": False,
            }
        )
    drawn = [p for p in points if p["x"] is not None and p["y"] is not None]
    flags = nondominated([(p["x"]["mean"], p["y"]["mean"]) for p in drawn])
    for p, flag in zip(drawn, flags, strict=True):
        p["nondominated"] = bool(flag)
    return {
        "objective": obj,
        "points": points,
        "hv": _hypervolumes(inp.seeds, points, bx, by),
        "which": which_omega(points),
    }


def _rel(v: float | None, base: float | None) -> float | None:
    return None if v is None or base is None else relative(v, base)


def _hypervolumes(
    seeds: Sequence[int],
    points: Sequence[dict[str, Any]],
    bx: Sequence[float | None],
    by: Sequence[float | None],
) -> dict[str, Any]:
    """Each seed's hypervolume of its Omega policies (those that ran), relative to its pi_beta;
    None at a seed without pi_beta, with pi_beta's value 0 or without an Omega policy."""
    per_seed: list[float | None] = []
    for i, _ in enumerate(seeds):
        pts = []
        for p in points[1:]:  # the Omega policies, not pi_beta
            x, y = p["per_seed"][i]
            rx, ry = _rel(x, bx[i]), _rel(y, by[i])
            if rx is not None and ry is not None:
                pts.append((rx, ry))
        usable = bx[i] is not None and by[i] is not None and bx[i] != 0 and by[i] != 0
        per_seed.append(hypervolume(pts) if usable and pts else None)
    return {"per_seed": per_seed, "interval": _interval(per_seed)}


def which_omega(points: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """For each share in :data:`KEEP_LEVELS`: among the Omega policies whose mean kept share of
    pi_beta's baseline objective (per seed, paired) is at least it, the one with the highest mean
    metric (ties: the one that keeps more). ``choice`` is None when no Omega keeps that much."""
    omegas = [p for p in points[1:] if p["kept"] is not None and p["y"] is not None]
    out = []
    for keep in KEEP_LEVELS:
        ok = [p for p in omegas if p["kept"]["mean"] >= keep - 1e-12]
        best = max(ok, key=lambda p: (p["y"]["mean"], p["kept"]["mean"]), default=None)
        out.append({"keep": keep, "choice": best})
    return out


def front_rows(front: dict[str, Any]) -> list[dict[str, Any]]:
    """The front as table rows (the DVC plot's TSV): one per policy with both means."""
    obj: Objective = front["objective"]
    rows = []
    for p in front["points"]:
        if p["x"] is None or p["y"] is None:
            continue
        h = p["omega_human"]
        row: dict[str, Any] = {
            "policy": "pi_beta" if h is None else f"omega_h={h:g}",
            "omega_human": "" if h is None else h,
        }
        for axis, name in (("x", "baseline"), ("y", "metric")):
            iv = p[axis]
            scale = obj.scale if axis == "x" else 1.0
            row[name] = iv["mean"] * scale
            row[f"{name}_low"] = "" if iv["low"] is None else iv["low"] * scale
            row[f"{name}_high"] = "" if iv["high"] is None else iv["high"] * scale
        row["nondominated"] = int(p["nondominated"])
        row["seeds"] = p["x"]["n"]
        rows.append(row)
    return rows
