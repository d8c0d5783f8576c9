"""Queries saved (the paper's Q3): labelled queries a policy needed to reach a level of the
preference metric, bootstrapped from pi_beta against from scratch.

Everything here is read from the learning curves (one row per finished training episode, with
the ``queries`` the reward learner held while it ran), so the level and the runs it is compared
with are in the same currency: training episodes of the stochastic policy.

For run seed s, with ``level`` l:

- ``base``: pi_beta's metric, the mean of the last ``window`` episodes of its training curve;
- ``top``: the same for the bootstrapped Omega_H = 1 policy (the sweep's curve);
- ``L = base + l (top - base)``: l of the Omega_H = 1 policy's gain over pi_beta;
- a run reaches L at the first episode where the rolling mean (``window`` episodes) of the metric
  is >= L while the rolling env return is >= ``keep`` of pi_beta's (the baseline objective kept;
  for a negative pi_beta return, no more than ``1 - keep`` of its magnitude below it). Its queries
  to L are that episode's ``queries``; None when it never does within its budget.

A seed whose Omega_H = 1 policy gained nothing over pi_beta has no level (None).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from prefpipe.checks import t_interval


@dataclass(frozen=True)
class QueriesSpec:
    """The report stage's options for the queries-to-level table (``--queries-*``)."""

    level: float = 0.9
    """Share of the bootstrapped Omega_H = 1 policy's metric gain over pi_beta to reach."""
    keep: float = 0.8
    """Share of pi_beta's env return a run must keep while at the level."""
    window: int = 20
    """Episodes of the rolling means (and of the curves' tails that set the level)."""
    variants: Mapping[str, str] = field(default_factory=dict)
    """More bootstrapped Omega_H = 1 runs to compare (another query selection, say): name ->
    the pattern of their sweep curves, with ``{item}`` (``<task>-1.0-<seed>``)."""

    def __post_init__(self) -> None:
        if not 0 < self.level <= 1:
            raise ValueError(f"queries level = {self.level}: must be in (0, 1]")
        if not 0 <= self.keep <= 1:
            raise ValueError(f"queries keep = {self.keep}: must be in [0, 1]")
        if self.window < 1:
            raise ValueError(f"queries window = {self.window}: must be >= 1")
        for name, pattern in self.variants.items():
            if "{item}" not in pattern:
                raise ValueError(f"queries variant {name!r}: {pattern!r} has no {{item}}")


def _usable(c: pd.DataFrame | None) -> bool:
    return c is not None and len(c) > 0 and {"metric", "env_return", "queries"} <= set(c)


def tail_mean(curve: pd.DataFrame, column: str, window: int) -> float:
    """Mean of ``column`` over the curve's last ``window`` rows (episodes)."""
    return float(curve[column].tail(window).mean())


def return_floor(base_return: float, keep: float) -> float:
    """The lowest env return that keeps ``keep`` of pi_beta's ``base_return``."""
    return base_return - (1 - keep) * abs(base_return)


def queries_to_level(
    curve: pd.DataFrame, level: float, min_return: float, window: int
) -> int | None:
    """``queries`` at the first episode whose rolling metric is >= ``level`` with a rolling env
    return >= ``min_return``; None when no episode is."""
    c = curve.sort_values("step", kind="stable")
    roll = c[["metric", "env_return"]].rolling(window, min_periods=window).mean()
    hit = (roll["metric"] >= level) & (roll["env_return"] >= min_return)
    if not hit.any():
        return None
    return int(c["queries"].to_numpy()[int(np.argmax(hit.to_numpy()))])


@dataclass(frozen=True)
class SeedLevel:
    """One run seed's level and the env-return floor that goes with it."""

    base: float
    top: float
    level: float
    min_return: float


def seed_level(
    baseline_curve: pd.DataFrame | None, top_curve: pd.DataFrame | None, spec: QueriesSpec
) -> SeedLevel | None:
    """The level L of one seed (module docstring); None without both curves or without a gain."""
    if baseline_curve is None or top_curve is None:
        return None
    if not ({"metric", "env_return"} <= set(baseline_curve) and len(baseline_curve)):
        return None
    if not _usable(top_curve):
        return None
    base = tail_mean(baseline_curve, "metric", spec.window)
    top = tail_mean(top_curve, "metric", spec.window)
    if not top > base:
        return None
    floor = return_floor(tail_mean(baseline_curve, "env_return", spec.window), spec.keep)
    return SeedLevel(base, top, base + spec.level * (top - base), floor)


def rolling_mean(y: np.ndarray | pd.Series, window: int) -> np.ndarray:
    """Trailing mean over ``window`` values (fewer at the start), as float."""
    s = pd.Series(np.asarray(y, dtype=float))
    return np.asarray(s.rolling(window, min_periods=1).mean().to_numpy(), dtype=float)


def _summary(values: Sequence[int | None], ran: Sequence[bool]) -> dict[str, Any]:
    """Per seed, and mean with a 95% t-interval only when every seed that ran reached the
    level. A seed with no run (``ran`` false) is neither reached nor "not reached"."""
    reached = [v for v in values if v is not None]
    n_ran = sum(bool(r) for r in ran)
    out: dict[str, Any] = {
        "per_seed": list(values),
        "ran": [bool(r) for r in ran],
        "reached": len(reached),
        "seeds": n_ran,
        "mean": None,
        "low": None,
        "high": None,
    }
    if n_ran and len(reached) == n_ran:
        iv = t_interval([float(v) for v in reached])
        out.update(mean=iv.mean, low=iv.low, high=iv.high)
    return out


def queries_table(
    seeds: Sequence[int],
    baseline_curves: Sequence[pd.DataFrame | None],
    variants: Mapping[str, Sequence[pd.DataFrame | None]],
    top: str,
    spec: QueriesSpec,
) -> dict[str, Any]:
    """Queries to L per variant (name -> one curve per seed, None where not run).

    ``top`` names the variant whose final metric sets L (the bootstrapped Omega_H = 1 sweep).
    Returns ``{"levels": [...per seed or None], "variants": {name: summary}}``, where a summary
    is that of :func:`_summary`, or None for a variant with no curve at all. A seed whose L is
    None (no gain) counts as run but not reached: no level, no queries to it.
    """
    levels = [seed_level(b, t, spec) for b, t in zip(baseline_curves, variants[top], strict=True)]
    out: dict[str, Any] = {
        "level_share": spec.level,
        "keep": spec.keep,
        "window": spec.window,
        "seeds": list(seeds),
        "levels": [None if lv is None else asdict(lv) for lv in levels],
        "variants": {},
    }
    for name, curves in variants.items():
        if not any(_usable(c) for c in curves):
            out["variants"][name] = None
            continue
        per_seed: list[int | None] = []
        budget: list[int | None] = []
        ran = [c is not None and _usable(c) for c in curves]
        for lv, c, r in zip(levels, curves, ran, strict=True):
            if r and c is not None:
                hit = (
                    None
                    if lv is None
                    else queries_to_level(c, lv.level, lv.min_return, spec.window)
                )
                per_seed.append(hit)
                budget.append(int(c["queries"].max()))
            else:
                per_seed.append(None)
                budget.append(None)
        out["variants"][name] = {**_summary(per_seed, ran), "budget": budget}
    return out


def curve_by_queries(
    curves: Sequence[pd.DataFrame | None], column: str, window: int, points: int = 60
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Seeds' rolling ``column`` against queries used, on one grid: (grid, mean, low, high),
    the band a 95% t-interval over seeds (the mean alone, low = high, with one seed). Each
    seed's value at q is that of its last episode run with at most q queries; the grid spans
    the queries every seed has reached. None without a usable curve."""
    usable = [c for c in curves if c is not None and _usable(c)]
    if not usable:
        return None
    series = []
    for c in usable:
        c = c.sort_values("step", kind="stable")
        y = rolling_mean(c[column], window)
        series.append((c["queries"].to_numpy(float), y))
    lo = max(float(q.min()) for q, _ in series)
    hi = min(float(q.max()) for q, _ in series)
    grid = np.linspace(lo, hi, points) if hi > lo else np.array([lo])
    ys = np.stack([y[np.searchsorted(q, grid, side="right") - 1] for q, y in series])
    mean = ys.mean(axis=0)
    if len(series) < 2:
        return grid, mean, mean, mean
    bands = [t_interval(ys[:, j].tolist()) for j in range(len(grid))]
    low = np.array([b.low for b in bands], dtype=float)
    high = np.array([b.high for b in bands], dtype=float)
    return grid, mean, low, high
