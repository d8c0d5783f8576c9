"""The baseline objective during each sweep policy's training, read from its learning curve.

A sweep policy starts as pi_beta; if its env return falls while it trains, it is trading the
baseline objective away (or exploiting the learned reward) before any evaluation says so. For
each sweep item this compares the mean env return of its last ``window`` training episodes
with that of its first ``window``: pi_beta's own sampled episodes when they end inside
``sweep.critic_warmup_steps`` (49,152 steps in params.yaml: 48 or more episodes on every task,
measured), where only the critic learns. An item is flagged when the last mean is below
``keep`` of the first: :class:`prefpipe.checks.Bound`'s ``min_ratio`` (first - (1 - keep)
|first|), so that a negative start still asks for "not much worse". ``window`` and
``keep`` are the report's ``queries_window`` and ``queries_keep``.

Measured on LunarLander seeds 5-9 (reports/lunar-fresh's curves, window 20, keep 0.8): it flags
the two policies whose deterministic evaluation crashed in 66% and 74% of episodes (last/first
0.41 and 0.39) and no other of the 25 items (all 0.82 or more); the one crashing in 30% of its
episodes (Omega_H = 0.5, seed 9) is not flagged (0.86). So it warns of a collapse, not of every
policy that fails check 3.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from prefpipe.checks import Bound


def drift_cell(curve: pd.DataFrame | None, window: int, keep: float) -> dict[str, Any]:
    """One item's first and last mean env return, their ratio and whether it kept ``keep``."""
    if curve is None:
        return {"status": "not run"}
    if "env_return" not in curve or len(curve) < 2 * window:
        return {"status": "short", "episodes": len(curve)}
    ret = curve["env_return"].to_numpy(dtype=float)
    first, last = float(ret[:window].mean()), float(ret[-window:].mean())
    kept = Bound("env_return", "min_ratio", keep)
    return {
        "status": "ok" if kept.ok(last, first) else "drifted",
        "first": first,
        "last": last,
        "ratio": last / first if first > 0 else None,
        "floor": kept.bound(first),
    }


def training_drift(
    seeds: Sequence[int],
    sweep_curves: Mapping[float, Sequence[pd.DataFrame | None]],
    window: int,
    keep: float,
) -> dict[str, Any]:
    """Rows per Omega_H of :func:`drift_cell` per seed, and the number of drifted items."""
    rows: list[dict[str, Any]] = [
        {"omega_human": h, "cells": [drift_cell(c, window, keep) for c in sweep_curves[h]]}
        for h in sorted(sweep_curves)
    ]
    drifted = sum(c["status"] == "drifted" for r in rows for c in r["cells"])
    return {"seeds": list(seeds), "rows": rows, "drifted": drifted, "window": window, "keep": keep}
