"""Runs and profiles side by side in 80 columns: the summary metrics of ``dvc exp show``.

``dvc exp show`` names each metric by its file (``reports/metrics/summary/lunar.json:pi_beta``)
and lists every params key, so at 80 columns every cell is an ellipsis. This table has one row
per experiment and task, the summary's figures as columns, and below it the params that differ
between the experiments. Input: the records of :func:`dvc.api.exp_show`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

SUMMARY = re.compile(r"^reports/metrics/summary/(?P<task>[^/]+)\.json:(?P<key>.+)$")
COLUMNS = (("pi_beta", "π_β"), ("wH0.0", "Ω_H=0"), ("wH1.0", "Ω_H=1"), ("hv", "hv"))
"""Summary keys shown, with their column titles."""
SKIP = ("Experiment", "rev", "typ", "Created", "parent", "State", "Executor")


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _name(r: Mapping[str, Any]) -> str:
    return str(r.get("Experiment") or r.get("rev") or "?")[:14]


def compare_table(records: Sequence[Mapping[str, Any]]) -> str:
    """The table (rows: experiment x task) and the params that differ between the records."""
    tasks = sorted({m["task"] for r in records for k in r if (m := SUMMARY.match(k))})
    head = ["experiment", "profile", "task", *(t for _, t in COLUMNS)]
    rows = [head]
    for r in records:
        for t in tasks:
            vals = [r.get(f"reports/metrics/summary/{t}.json:{k}") for k, _ in COLUMNS]
            if all(v is None for v in vals):
                continue
            rows.append([_name(r), _cell(r.get("profile")), t, *map(_cell, vals)])
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    params = sorted(
        k
        for k in {k for r in records for k in r}
        if k not in SKIP and not SUMMARY.match(k) and ":" not in k and "/" not in k
    )
    changed = [k for k in params if len({repr(r.get(k)) for r in records}) > 1]
    if changed:
        lines += ["", "params that differ:"]
        for k in changed:
            values = ", ".join(f"{_name(r)}: {_cell(r.get(k))}" for r in records)
            lines.append(f"  {k}: {values}"[:80])
    return "\n".join(line.rstrip() for line in lines) + "\n"
