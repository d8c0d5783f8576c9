"""The README's Table I: a result set's evaluation metrics as one Markdown table.

``python -m prefpipe.summary_table reports/reproduction`` prints it; tests/test_summary_table.py
checks that the README holds exactly what this prints for the committed acceptance run, so the
README's figures come from metrics, never from a hand. Means over the set's seeds (those its
params.yaml names), 50 deterministic evaluation episodes per policy and seed.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from prefpipe.tasks import get_task


def task_columns(name: str) -> tuple[tuple[str, str, float, str], ...]:
    """(title, metrics key, scale, format) of a task's two columns: its preference metric and
    its first declared outcome (:attr:`prefpipe.tasks.Task.outcomes`), both named by the task."""
    task = get_task(name)
    unit = f" ({task.metric_unit})" if task.metric_unit else ""
    cols = [
        (
            f"{name}: {task.metric_name}{unit}",
            "metric",
            1.0,
            _METRIC_FORMAT.get(task.metric_unit, "{:.3f}"),
        )
    ]
    for key, label in list(task.outcomes.items())[:1]:
        cols.append((f"{label} (%)", f"{key}_mean", 100.0, "{:.0f}"))
    return tuple(cols)


_METRIC_FORMAT = {"%": "{:.1f}", "m": "{:.3f}"}


def _mean(files: Sequence[Path], key: str) -> float | None:
    values = []
    for f in files:
        if not f.is_file():
            return None
        v = json.loads(f.read_text()).get(key)
        if v is None:
            return None
        values.append(float(v))
    return float(np.mean(values)) if values else None


def summary_table(result_set: Path) -> str:
    """Rows pi_beta and each Omega_H of the set's params, a column pair per task it ran."""
    params = yaml.safe_load((result_set / "params.yaml").read_text())
    seeds, omegas = params["seeds"], params["omegas"]
    tasks = list(params["tasks"])
    columns = {t: task_columns(t) for t in tasks}
    m = result_set / "metrics"
    # (row name, stage, item infix): pi_beta's items are <task>-<seed>, Omega's <task>-<w>-<seed>
    rows = [("π<sub>β</sub>", "evaluate_baseline", "")]
    rows += [(f"Ω<sub>H</sub> = {w:g}", "evaluate", f"-{float(w)}") for w in omegas]
    head = ["policy", *[title for t in tasks for title, *_ in columns[t]]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, stage, infix in rows:
        cells = [name]
        for t in tasks:
            files = [m / stage / f"{t}{infix}-{s}.json" for s in seeds]
            for _, key, scale, fmt in columns[t]:
                v = _mean(files, key)
                cells.append("—" if v is None else fmt.format(scale * v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m prefpipe.summary_table RESULT_SET")
    sys.stdout.write(summary_table(Path(sys.argv[1])))
