"""Table I and Table II as the paper reports them, the learned-reward audit, the summary file.

Each cell is the mean over seeds with its 95% t-interval, the change against pi_beta, and the
paper's value where the paper has one. A cell whose items have not run says so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from prefpipe.checks import PAPER_TABLE_I, PAPER_TABLE_II, preference_return, t_interval
from prefpipe.report.inputs import Metrics, TaskInputs, flatten


@dataclass(frozen=True)
class Row:
    """One Table I row: an evaluate key, shown times ``scale`` with ``digits`` decimals."""

    key: str
    name: str
    unit: str = ""
    scale: float = 1.0
    digits: int = 1
    rate: bool = False
    """A fraction shown in %: its change is in points, never relative."""


def _rate(key: str, name: str) -> Row:
    return Row(key, name, "%", 100.0, 1, rate=True)


GENERIC_OUTCOMES = (
    _rate("success_mean", "success"),
    _rate("crash_mean", "crash"),
    _rate("timeout_mean", "time-out"),
    _rate("collision_mean", "collisions"),
)
"""Table I's outcome rows of a task that names none (:attr:`prefpipe.tasks.Task.outcomes`):
those its evaluation recorded."""


def table_rows(
    outcomes: Mapping[str, str], metric_name: str, metric_unit: str, evals: list[Metrics]
) -> list[Row]:
    """Table I's rows: the task's metric, env return, outcome rates (``outcomes``: the task's
    episode_stats keys and their row names), true R_p and R_H returns."""
    digits = 1 if metric_unit == "%" else 3
    rows = tuple(_rate(f"{k}_mean", name) for k, name in outcomes.items()) or tuple(
        r for r in GENERIC_OUTCOMES if any(r.key in e for e in evals)
    )
    return [
        Row("metric", metric_name, metric_unit, 1.0, digits),
        Row("env_return_mean", "env return (R<sub>β</sub>)"),
        *rows,
        Row("preference_return_mean", "true R<sub>p</sub> return"),
        Row("oracle_return_mean", "true R<sub>H</sub> (oracle) return"),
    ]


def _num(v: float, digits: int) -> str:
    return f"{v:,.{digits}f}"


def _values(
    rows: Sequence[Metrics | None], key: str, weight: float
) -> tuple[list[float], int, bool]:
    """Finite values of ``key`` per seed, the number of items run, whether a run one lacked it."""
    run = [r for r in rows if r is not None]
    vals = []
    for r in run:
        v = preference_return(r, weight) if key == "preference_return_mean" else r.get(key)
        if v is not None and math.isfinite(float(v)):
            vals.append(float(v))
    return vals, len(run), len(vals) < len(run)


def cell(
    row: Row,
    rows: Sequence[Metrics | None],
    weight: float,
    base_mean: float | None,
    paper: str | None = None,
) -> dict[str, Any]:
    """One cell: ``text`` (mean), ``interval``, ``delta`` vs pi_beta, ``paper``, ``status``."""
    vals, n_run, lacking = _values(rows, row.key, weight)
    out: dict[str, Any] = {"paper": paper, "mean": None}
    if not vals:
        out["status"] = "not recorded" if n_run else "not run"
        out["text"] = out["status"]
        return out
    iv = t_interval([v * row.scale for v in vals])
    d = row.digits
    out.update(status="ok", mean=iv.mean, text=_num(iv.mean, d) + (row.unit if row.rate else ""))
    if iv.low is None or iv.high is None:
        out["interval"] = "1 seed, no interval"
    else:
        out["interval"] = f"95% CI [{_num(iv.low, d)}, {_num(iv.high, d)}], {iv.n} seeds"
    if len(vals) < len(rows):
        out["interval"] += f" ({len(rows) - len(vals)} of {len(rows)} seeds not run)"
    if lacking:
        out["interval"] += " (some seeds did not record it)"
    if base_mean is not None:
        delta = iv.mean - base_mean
        text = f"{delta:+,.{d}f}" + (" pts" if row.rate else "")
        if not row.rate and base_mean != 0:
            text += f" ({delta / abs(base_mean):+.0%})"
        out["delta"] = text + " vs π<sub>β</sub>"
    return out


def _paper_metric(task: str, h: float | None, unit: str) -> str | None:
    paper = PAPER_TABLE_I.get(task, {})
    key = 0.0 if h is None else h
    if key not in paper:
        return None
    note = " (its baseline, Ω = (1, 0))" if key == 0.0 else ""
    return f"paper {paper[key]:g}{unit}{note}"


def table_one(
    inp: TaskInputs,
    metric_name: str,
    metric_unit: str,
    weight: float,
    outcomes: Mapping[str, str],
) -> dict[str, Any]:
    """Table I of one task: ``columns`` (pi_beta, then each Omega_H) and ``rows`` of cells;
    ``outcomes`` as in :func:`table_rows`."""
    base = inp.per_seed["evaluate_baseline"]
    evals = [e for e in base if e] + [
        e for rs in inp.per_omega["evaluate"].values() for e in rs if e
    ]
    rows = table_rows(outcomes, metric_name, metric_unit, evals)
    cols: list[tuple[str, float | None, Sequence[Metrics | None]]] = [("π<sub>β</sub>", None, base)]
    cols += [
        (f"Ω<sub>H</sub> = {h:g}", h, inp.per_omega["evaluate"][h]) for h in sorted(inp.omegas)
    ]
    out_rows = []
    for row in rows:
        base_cell = cell(row, base, weight, None)
        cells = []
        for i, (_, h, items) in enumerate(cols):
            paper = _paper_metric(inp.task, h, metric_unit) if row.key == "metric" else None
            if i == 0:
                cells.append({**base_cell, "paper": paper})
            else:
                cells.append(cell(row, items, weight, base_cell["mean"], paper))
        unit = f" ({row.unit})" if row.unit and not row.rate else ""
        out_rows.append({"name": row.name + unit, "key": row.key, "cells": cells})
    derived = any(
        e is not None and e.get("preference_return_mean") is None for e in [*base, *evals]
    )
    return {"columns": [c[0] for c in cols], "rows": out_rows, "rp_derived": derived}


def human_seeds(inp: TaskInputs) -> tuple[list[int], list[int]]:
    """Seeds whose labels came from people, and from the oracle (label metrics' ``source``)."""
    human, oracle = [], []
    for s, m in zip(inp.seeds, inp.per_seed["label"], strict=True):
        if m is not None and m.get("source") == "human":
            human.append(s)
        elif m is not None:
            oracle.append(s)
    return human, oracle


def teacher_rows(inp: TaskInputs) -> list[dict[str, Any]]:
    """Table II rows, one per simulated teacher the label stage ran (its metrics' ``teachers``;
    none for older outputs): agreement with the error-free R_H heuristic on the queries both
    answer strictly, in the synthetic column, as mean over seeds."""
    per_seed = [m.get("teachers") if m is not None else None for m in inp.per_seed["label"]]
    names = list(dict.fromkeys(n for t in per_seed if isinstance(t, dict) for n in t))
    row = _rate("agreement", "agreement")
    none = {"status": "n/a", "text": "—", "mean": None, "paper": None}
    rows = []
    for name in names:
        items = [t.get(name) if isinstance(t, dict) else None for t in per_seed]
        c = cell(row, items, 1.0, None)
        rows.append({"name": f"teacher {name}: agrees with R_H (%)", "cells": [none, c, none]})
    return rows


def table_two(inp: TaskInputs, metric_unit: str, weight: float) -> dict[str, Any] | None:
    """Table II (pi_beta, 100% synthetic, Real at the largest Omega_H swept, ``omega_human``:
    the paper's is 1), when any seed has human labels, and a row per simulated teacher
    (:func:`teacher_rows`) when the label stage ran them."""
    human, oracle = human_seeds(inp)
    teachers = teacher_rows(inp)
    top = max(inp.omegas)
    with_humans = bool(human)
    if not with_humans and not teachers:
        return None
    cols = {
        "pi_beta": "π<sub>β</sub>",
        "synthetic": "100% HR., synthetic oracle",
        "real": "Real (human labels)",
    }
    rows = _policy_rows(inp, top, metric_unit, weight, human, oracle) if with_humans else []
    return {
        "columns": list(cols.values()),
        "rows": rows + teachers,
        "human_seeds": human,
        "omega_human": top,
    }


def _policy_rows(
    inp: TaskInputs,
    h: float,
    metric_unit: str,
    weight: float,
    human: list[int],
    oracle: list[int],
) -> list[dict[str, Any]]:
    """The paper's rows: the metric and env return of pi_beta, of the sweep at Omega_H ``h`` on
    the oracle's seeds and on the human-labelled seeds (the paper's values only at h = 1)."""
    ev = dict(zip(inp.seeds, inp.per_omega["evaluate"][h], strict=True))
    cols = {
        "pi_beta": inp.per_seed["evaluate_baseline"],
        "synthetic": [ev[s] for s in oracle],
        "real": [ev[s] for s in human],
    }
    paper = PAPER_TABLE_II.get(inp.task, {}) if h == 1.0 else {}
    digits = 1 if metric_unit == "%" else 3
    rows = []
    for key, name, d in (("metric", "metric", digits), ("env_return_mean", "env return", 1)):
        row = Row(key, name, digits=d)
        base = cell(row, cols["pi_beta"], weight, None)["mean"]
        cells = []
        for col, items in cols.items():
            pv = paper.get(col, {}).get("metric" if key == "metric" else "env_return")
            c = cell(row, items, weight, None if col == "pi_beta" else base)
            if not items:
                c.update(status="not run", text="no seed with these labels", mean=None)
            c["paper"] = None if pv is None else f"paper {pv:g}"
            cells.append(c)
        rows.append({"name": name, "cells": cells})
    return rows


FAILURE_ENDINGS = ("crash", "collision")
"""Endings of :data:`prefpipe.audit.ENDINGS` that the baseline objective counts as failures
(Hopper's fall is its ``crash``); ``success`` is not one."""
AUDITED = {"beta": "R^_beta", "human": "R^_H"}
"""The audit's key prefixes (``audit_<name>_...``) and the learned reward each stands for."""


def audit_warnings(flat: Mapping[str, Any], seed: int) -> list[str]:
    """One line per learned reward and failure ending whose absorbing value is at or above the
    reward's mean on real steps: in the fixed-horizon view PPO trains in, each step left after
    such an ending pays at least what living on pays, so the reward does not teach avoiding it.

    Measured (reports/lunar-fresh, LunarLander seeds 5-9): R^_H's crash value was above living
    at seeds 6 and 9 only (+0.31 vs +0.04, +0.24 vs +0.07), the two seeds whose sweep policies
    collapsed (74% and 66% crashes at one Omega each); at seeds 5, 7, 8 it was 0.2-0.5 below.
    It is a warning, not a forecast: at social navigation's seed 0 (the default run) R^_H's
    collision value (-0.031) is above its living mean (-0.097, the time penalty), and the sweep
    policies collide in 2-4% of episodes (pi_beta 0%), inside check 3's bound.
    """
    out = []
    for name, label in AUDITED.items():
        live = flat.get(f"audit_{name}_live_reward")
        for kind in FAILURE_ENDINGS:
            value = flat.get(f"audit_{name}_absorbing_{kind}")
            if isinstance(live, int | float) and isinstance(value, int | float) and value >= live:
                out.append(
                    f"seed {seed}: {label} pays {value:+.3f} per step after a {kind}, "
                    f"at or above its {live:+.3f} while living"
                )
    return out


ENDING_NAMES = {"crash": "a crash", "success": "a success", "collision": "a collision"}
"""The audit's endings in words; Hopper's ``crash`` is a fall (:data:`TASK_ENDING_NAMES`)."""
TASK_ENDING_NAMES = {"hopper": {"crash": "a fall"}}
POLICY_NAMES = {
    "pi_beta": "π<sub>β</sub>'s episodes",
    "pi_beta_sampled": "π<sub>β</sub>'s noisy episodes",
    "random": "a random policy's episodes",
    "all": "all episodes",
}
REWARD_NAMES = {"beta": "R^<sub>β</sub>", "human": "R^<sub>H</sub>"}


def audit_row_name(key: str, task: str = "") -> str:
    """What an ``audit_*`` key measures, in words (HTML); the key itself when unknown."""
    endings = ENDING_NAMES | TASK_ENDING_NAMES.get(task, {})
    parts = key.removeprefix("audit_").split("_", 1)
    if len(parts) < 2 or parts[0] not in REWARD_NAMES:
        return {"audit_seconds": "time the audit took (s)"}.get(key, key)
    r, rest = REWARD_NAMES[parts[0]], parts[1]
    if rest.startswith("absorbing_"):
        end = rest.removeprefix("absorbing_")
        return f"{r} per step after {endings.get(end, end)}"
    if rest.startswith("n_"):
        end = rest.removeprefix("n_")
        return f"episodes ending in {endings.get(end, end)} (for {r})"
    if rest.startswith("kendall_"):
        pol = rest.removeprefix("kendall_")
        return f"rank agreement of {r} with the true reward, {POLICY_NAMES.get(pol, pol)}"
    return {
        "live_reward": f"{r} per step while the episode lives (mean)",
        "pair_accuracy": f"{r} orders fresh segment pairs as the oracle (share)",
        "pairs": "fresh pairs the oracle answers strictly",
        "preference_accuracy": f"{r} agrees with the oracle where the preference decides (share)",
        "preference_pairs": "pairs the preference decides (R<sub>β</sub> alone would differ)",
    }.get(rest, key)


def _warned(key: str, flat: Mapping[str, Any] | None) -> bool:
    """Whether ``key``'s cell is a warning of :func:`audit_warnings` (a failure ending paying at
    least the living mean)."""
    if flat is None:
        return False
    for name in AUDITED:
        for kind in FAILURE_ENDINGS:
            if key == f"audit_{name}_absorbing_{kind}":
                live, v = flat.get(f"audit_{name}_live_reward"), flat.get(key)
                return isinstance(live, int | float) and isinstance(v, int | float) and v >= live
    return False


def audit(inp: TaskInputs) -> dict[str, Any]:
    """The ``audit_*`` keys of fit_reward and train_baseline per seed, whatever they hold, named
    in words (:func:`audit_row_name`), each cell flagged ``warn`` where :func:`audit_warnings`
    warns, and those warnings per stage."""
    out: dict[str, Any] = {}
    for stage in ("train_baseline", "fit_reward"):
        per_seed = inp.per_seed[stage]
        flat = [None if m is None else flatten(m) for m in per_seed]
        keys = sorted({k for f in flat if f for k in f if k.startswith("audit_")})
        out[stage] = {
            "keys": keys,
            "not_run": [s for s, f in zip(inp.seeds, flat, strict=True) if f is None],
            "rows": [
                {
                    "key": k,
                    "name": audit_row_name(k, inp.task),
                    "cells": ["not run" if f is None else f.get(k, "—") for f in flat],
                    "warn": [_warned(k, f) for f in flat],
                }
                for k in keys
            ],
            "warnings": [
                w
                for s, f in zip(inp.seeds, flat, strict=True)
                if f is not None
                for w in audit_warnings(f, s)
            ],
        }
    return out


def _sig(v: float | None, digits: int = 3) -> float | None:
    if v is None or not math.isfinite(v) or v == 0:
        return v
    return round(v, max(0, digits - 1 - math.floor(math.log10(abs(v)))))


def summary(
    inp: TaskInputs, weight: float, front: Mapping[str, Any] | None = None
) -> dict[str, float | None]:
    """The task's metric (mean over seeds, 3 significant digits) for pi_beta and the two extreme
    Omega_H, and the front's hypervolume (``hv``, mean over seeds; see
    :mod:`prefpipe.report.front`): four short keys, so that ``dvc metrics show`` of all tasks
    fits 80 columns."""
    row = Row("metric", "metric")
    out = {"pi_beta": _sig(cell(row, inp.per_seed["evaluate_baseline"], weight, None)["mean"])}
    hs = sorted(inp.omegas)
    for h in dict.fromkeys([hs[0], hs[-1]]):
        out[f"wH{h}"] = _sig(cell(row, inp.per_omega["evaluate"][h], weight, None)["mean"])
    if front is not None:
        hv = front["hv"]["interval"]
        out["hv"] = None if hv is None else _sig(hv["mean"])
    return out
