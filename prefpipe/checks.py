"""The method's six acceptance checks per task, computed from the stages' metrics dicts.

Each check returns ``{"pass": True | False | None, "rule": ..., <the numbers behind it>}``;
``None`` means it could not be decided (an input not run, fewer than 2 seeds for an interval,
a task that sets no competence bar, an unknown task) and ``"why"`` says so. ``n`` is the number
of seeds; paired differences are taken per seed. Each task's thresholds are its
:attr:`prefpipe.tasks.Task.thresholds` (a :class:`TaskThresholds`, defined in its module).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from prefpipe.tasks import get_task
from prefpipe.tasks.base import Bound, TaskThresholds

Metrics = Mapping[str, Any]
Check = dict[str, Any]

# Paper Table I (Marta et al., ICRA 2023): the metric of each policy, keyed by Omega_H; the
# paper's "Baseline" column is Omega = (1, 0). Lunar in % of steps approaching from the right,
# Hopper in m of mean torso height, social navigation as the normalized SFM force intensity.
PAPER_TABLE_I: dict[str, dict[float, float]] = {
    "lunar": {0.0: 54.6, 0.25: 73.8, 0.5: 80.0, 0.75: 79.1, 1.0: 81.6},
    "hopper": {0.0: 0.97, 0.25: 1.1, 0.5: 1.13, 0.75: 1.11, 1.0: 1.16},
    "social_nav": {0.0: 0.37, 0.25: 0.42, 0.5: 0.45, 0.75: 0.45, 1.0: 0.51},
}
# Paper Table II (social navigation, Omega_H = 1): "Rwd." is the paper's average reward, whose
# scale differs from our episode return; "Metric" as in Table I.
PAPER_TABLE_II: dict[str, dict[str, dict[str, float]]] = {
    "social_nav": {
        "pi_beta": {"env_return": 1.6, "metric": 0.37},
        "synthetic": {"env_return": 1.26, "metric": 0.51},
        "real": {"env_return": 1.39, "metric": 0.47},
    }
}

SPEARMAN_MIN = 0.8
"""(2) Spearman correlation of Omega_H with the mean metric."""
ORACLE_DROP_MAX = 0.2
"""(4) largest relative drop of the true R_H return from Omega_H = 0 to Omega_H = 1."""
LEVEL = 0.95


@dataclass(frozen=True)
class Interval:
    """Mean and two-sided t-interval of ``n`` values (``low``/``high`` None when n < 2)."""

    mean: float
    n: int
    low: float | None
    high: float | None


def t_interval(values: Sequence[float], level: float = LEVEL) -> Interval:
    """Mean +- t_{(1+level)/2, n-1} s / sqrt(n), s the sample standard deviation (ddof 1)."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        raise ValueError("t_interval of no values")
    mean = float(x.mean())
    if len(x) < 2:
        return Interval(mean, 1, None, None)
    half = float(stats.t.ppf((1 + level) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return Interval(mean, len(x), mean - half, mean + half)


@dataclass(frozen=True)
class TaskMetrics:
    """One task's metrics dicts, per seed (None where the item has not run)."""

    task: str
    seeds: tuple[int, ...]
    evaluate: Mapping[float, Sequence[Metrics | None]]
    """Omega_H -> evaluate's JSON per seed."""
    baseline: Sequence[Metrics | None]
    """evaluate_baseline's JSON (pi_beta) per seed."""
    train_baseline: Sequence[Metrics | None]
    preference_weight: float
    """w in R_H = R_beta + w R_p (to recover R_p's return where evaluate did not write it)."""


def preference_return(m: Metrics, weight: float) -> float | None:
    """Mean true R_p return: evaluate's ``preference_return_mean``, or (R_H - R_beta) / w."""
    if m.get("preference_return_mean") is not None:
        return float(m["preference_return_mean"])
    if weight and m.get("oracle_return_mean") is not None and m.get("env_return_mean") is not None:
        return (float(m["oracle_return_mean"]) - float(m["env_return_mean"])) / weight
    return None


class _Undecided(Exception):
    """A check cannot be decided; its message says why."""


def _value(m: Metrics | None, key: str, what: str, weight: float = 0.0) -> float:
    if m is None:
        raise _Undecided(f"not run: {what}")
    v = preference_return(m, weight) if key == "preference_return_mean" else m.get(key)
    if v is None or not math.isfinite(float(v)):
        raise _Undecided(f"{what} has no {key}")
    return float(v)


def _per_seed(m: TaskMetrics, key: str, h: float | None) -> list[float]:
    """``key`` per seed from evaluate at Omega_H ``h`` (None: evaluate_baseline, pi_beta)."""
    if h is None:
        rows, stage = m.baseline, "evaluate_baseline"
    elif h in m.evaluate:
        rows, stage = m.evaluate[h], "evaluate"
    else:
        raise _Undecided(f"Omega_H = {h} is not in params omegas")
    mid = "" if h is None else f"-{h}"
    return [
        _value(r, key, f"{stage} {m.task}{mid}-{s}", m.preference_weight)
        for s, r in zip(m.seeds, rows, strict=True)
    ]


def _thresholds(m: TaskMetrics) -> TaskThresholds:
    try:
        return get_task(m.task).thresholds
    except KeyError as err:
        raise _Undecided(f"no thresholds: {err.args[0]}") from None


def _mean(m: TaskMetrics, key: str, h: float | None) -> float:
    return float(np.mean(_per_seed(m, key, h)))


def _interval_dict(iv: Interval) -> dict[str, Any]:
    return {"n": iv.n, "mean": iv.mean, "ci_low": iv.low, "ci_high": iv.high}


def _paired(m: TaskMetrics, key: str) -> Interval:
    hi, lo = _per_seed(m, key, 1.0), _per_seed(m, key, 0.0)
    if len(m.seeds) < 2:
        raise _Undecided(f"{len(m.seeds)} seed: a 95% interval needs at least 2")
    return t_interval([a - b for a, b in zip(hi, lo, strict=True)])


def check_effect(m: TaskMetrics) -> Check:
    """(1) D = metric(Omega_H = 1) - metric(Omega_H = 0) per seed: interval above 0, and mean D
    at least half the paper's gain."""
    th = _thresholds(m)
    d = _paired(m, "metric")
    base = _mean(m, "metric", 0.0)
    need = th.effect_abs if th.effect_abs is not None else (th.effect_rel or 0.0) * abs(base)
    ok = d.low is not None and d.low > 0 and d.mean >= need
    rule = "95% t-interval of D above 0 and mean D >= " + (
        f"{th.effect_abs:g}" if th.effect_abs is not None else f"{th.effect_rel:.1%} x metric(0)"
    )
    return {"pass": ok, "rule": rule, **_interval_dict(d), "required_mean": need}


def check_shape(m: TaskMetrics) -> Check:
    """(2) Every Omega_H > 0 has mean metric >= Omega_H = 0's; Spearman(Omega_H, mean) >= 0.8."""
    hs = sorted(m.evaluate)
    if 0.0 not in m.evaluate or len(hs) < 2:
        raise _Undecided("needs Omega_H = 0 and at least one other Omega in params")
    means = {h: _mean(m, "metric", h) for h in hs}
    below = [h for h in hs if h > 0 and means[h] < means[0.0]]
    ys = [means[h] for h in hs]
    # a constant series has no rank correlation (scipy warns and gives nan)
    rho = float(stats.spearmanr(hs, ys).statistic) if np.ptp(ys) > 0 else math.nan
    ok = not below and math.isfinite(rho) and rho >= SPEARMAN_MIN - 1e-9  # ranks: float noise
    return {
        "pass": ok,
        "rule": "mean metric(Omega_H) >= metric(0) for all Omega_H > 0; "
        f"Spearman >= {SPEARMAN_MIN}",
        "means": {str(h): means[h] for h in hs},
        "below_omega0": [str(h) for h in below],
        "spearman": rho if math.isfinite(rho) else None,
    }


def check_baseline_kept(m: TaskMetrics) -> Check:
    """(3) At every Omega, the task's outcome rates and env return stay near pi_beta's.

    The bound is on the mean over seeds. Each entry of ``per_omega`` also gives the values per
    seed, how many seeds are outside the bound on their own, and the worst seed, which a failure
    names: one seed's collapse and a shift of every seed fail the mean alike, and call for
    different remedies.
    """
    th = _thresholds(m)
    base = {b.key: _mean(m, b.key, None) for b in th.kept}
    per: dict[str, dict[str, Any]] = {}
    failures = []
    for h in sorted(m.evaluate):
        per[str(h)] = {}
        for b in th.kept:
            values = _per_seed(m, b.key, h)
            v = float(np.mean(values))
            bound = b.bound(base[b.key])
            ok = b.ok(v, base[b.key])
            worst = (max if b.kind.startswith("max") else min)(
                range(len(values)), key=lambda i: values[i]
            )
            outside = sum(not b.ok(x, base[b.key]) for x in values)
            per[str(h)][b.key] = {
                "value": v,
                "bound": bound,
                "ok": ok,
                "per_seed": dict(zip((str(s) for s in m.seeds), values, strict=True)),
                "seeds_outside": outside,
                "worst_seed": m.seeds[worst],
            }
            if not ok:
                failures.append(
                    f"Omega_H={h}: {b.key} {v:.3g} vs bound {bound:.3g} "
                    f"(seeds outside: {outside} of {len(values)}; "
                    f"worst: seed {m.seeds[worst]}, {values[worst]:.3g})"
                )
    rule = "; ".join(_bound_text(b) for b in th.kept)
    return {
        "pass": not failures,
        "rule": rule,
        "pi_beta": base,
        "per_omega": per,
        "failures": failures,
    }


def _bound_text(b: Bound) -> str:
    return {
        "min": f"{b.key} >= {b.limit:g}",
        "max": f"{b.key} <= {b.limit:g}",
        "min_vs_base": f"{b.key} >= pi_beta - {b.limit:g}",
        "max_vs_base": f"{b.key} <= pi_beta + {b.limit:g}",
        "min_ratio": f"{b.key} >= {b.limit:g} x pi_beta",
    }[b.kind]


def check_preference_moved(m: TaskMetrics) -> Check:
    """(4) The true R_p return rises from Omega_H = 0 to 1 (paired, interval above 0), and the
    true R_H (oracle) return drops by at most 20%."""
    d = _paired(m, "preference_return_mean")
    r0 = _mean(m, "oracle_return_mean", 0.0)
    r1 = _mean(m, "oracle_return_mean", 1.0)
    floor = r0 - ORACLE_DROP_MAX * abs(r0)
    ok = d.low is not None and d.low > 0 and r1 >= floor
    return {
        "pass": ok,
        "rule": "95% t-interval of the paired R_p return difference above 0; "
        f"R_H return(1) >= R_H return(0) - {ORACLE_DROP_MAX:.0%}",
        "preference_return_diff": _interval_dict(d),
        "oracle_return_omega0": r0,
        "oracle_return_omega1": r1,
        "oracle_return_floor": floor,
    }


def check_competent_baseline(m: TaskMetrics) -> Check:
    """(5) pi_beta does its task: the paper's bar per task (lunar: on R^_beta, few queries)."""
    th = _thresholds(m)
    if not (th.competent or th.competent_each or th.baseline_reward or th.max_baseline_queries):
        raise _Undecided(f"task {m.task!r} sets no competence bar (its thresholds' competent)")
    rewards = sorted({str(t.get("reward")) for t in m.train_baseline if t is not None})
    if th.baseline_reward is not None or th.max_baseline_queries is not None:
        if any(t is None for t in m.train_baseline):
            raise _Undecided("not run: train_baseline (some seed)")
    if th.baseline_reward is not None and rewards != [th.baseline_reward]:
        raise _Undecided(
            f"pi_beta was trained on reward {rewards}; this check is about "
            f"{th.baseline_reward!r} (task.{m.task}.baseline_reward)"
        )
    values = {b.key: _mean(m, b.key, None) for b in th.competent}
    failures = [
        f"{b.key} {values[b.key]:.3g}" for b in th.competent if not b.ok(values[b.key], None)
    ]
    per_seed = {b.key: _per_seed(m, b.key, None) for b in th.competent_each}
    for b in th.competent_each:
        failures += [
            f"seed {s}: {b.key} {v:.3g}"
            for s, v in zip(m.seeds, per_seed[b.key], strict=True)
            if not b.ok(v, None)
        ]
    out: dict[str, Any] = {"values": values}
    if per_seed:
        out["per_seed"] = {
            k: dict(zip((str(s) for s in m.seeds), v, strict=True)) for k, v in per_seed.items()
        }
    if th.max_baseline_queries is not None:
        queries = max(_queries(t) for t in m.train_baseline if t is not None)
        out["queries"] = queries
        if queries > th.max_baseline_queries:
            failures.append(f"queries {queries} > {th.max_baseline_queries}")
    rules = [_bound_text(b) for b in th.competent]
    rules += [f"each seed {_bound_text(b)}" for b in th.competent_each]
    if th.max_baseline_queries is not None:
        rules.append(f"oracle queries <= {th.max_baseline_queries}")
    return {"pass": not failures, "rule": "; ".join(rules), **out, "failures": failures}


def check_no_collapse(m: TaskMetrics) -> Check:
    """(6) No seed collapses: at every seed and every Omega, on its own, the task's bounds
    against that seed's pi_beta (a mean over seeds can hide one seed that crashes in a third of
    its episodes)."""
    th = _thresholds(m)
    if not th.collapse:
        raise _Undecided(f"no collapse bounds for task {m.task!r}")
    failures = []
    for b in th.collapse:
        base = _per_seed(m, b.key, None)
        for h in sorted(m.evaluate):
            values = _per_seed(m, b.key, h)
            for s, v, ref in zip(m.seeds, values, base, strict=True):
                if not b.ok(v, ref):
                    failures.append(
                        f"seed {s}, Omega_H={h}: {b.key} {v:.3g} vs bound {b.bound(ref):.3g}"
                    )
    rule = "at every seed and Omega: " + "; ".join(_bound_text(b) for b in th.collapse)
    return {"pass": not failures, "rule": rule, "failures": failures}


def _queries(train_baseline: Metrics) -> int:
    rm = train_baseline.get("reward_model") or {}
    q = rm.get("queries", train_baseline.get("queries"))
    if q is None:
        raise _Undecided("train_baseline metrics have no reward_model.queries")
    return int(q)


CHECKS: dict[str, Callable[[TaskMetrics], Check]] = {
    "effect": check_effect,
    "shape": check_shape,
    "baseline_kept": check_baseline_kept,
    "preference_moved": check_preference_moved,
    "competent_baseline": check_competent_baseline,
    "no_collapse": check_no_collapse,
}
"""The six checks, in the order the report shows them."""


def run_check(name: str, m: TaskMetrics) -> Check:
    """One check; an undecidable one gives ``{"pass": None, "why": ...}``."""
    try:
        return CHECKS[name](m)
    except _Undecided as why:
        return {"pass": None, "why": str(why)}


def run_checks(m: TaskMetrics) -> dict[str, Check]:
    """All six checks of one task, by name."""
    return {name: run_check(name, m) for name in CHECKS}
