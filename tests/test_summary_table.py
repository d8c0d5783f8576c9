"""The README's Table I is what `python -m prefpipe.summary_table` prints from the metrics."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from prefpipe.summary_table import summary_table

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_table_is_the_acceptance_runs_metrics() -> None:
    readme = (ROOT / "README.md").read_text()
    start, end = "<!-- summary-table:start -->\n", "<!-- summary-table:end -->"
    block = readme[readme.index(start) + len(start) : readme.index(end)]
    assert block == summary_table(ROOT / "reports" / "reproduction")


def test_means_over_the_sets_seeds_and_a_dash_for_a_missing_item(tmp_path: Path) -> None:
    params = {"tasks": ["lunar"], "seeds": [0, 1], "omegas": [0.0, 1.0]}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    for stage, name, metric, success in [
        ("evaluate_baseline", "lunar-0", 40.0, 1.0),
        ("evaluate_baseline", "lunar-1", 50.0, 0.5),
        ("evaluate", "lunar-0.0-0", 10.0, 0.0),
        ("evaluate", "lunar-0.0-1", 20.0, 1.0),
        ("evaluate", "lunar-1.0-0", 99.0, 1.0),  # seed 1 of Omega_H = 1 is missing
    ]:
        d = tmp_path / "metrics" / stage
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{name}.json").write_text(json.dumps({"metric": metric, "success_mean": success}))
    rows = summary_table(tmp_path).splitlines()
    assert rows[0] == "| policy | lunar: airborne steps right of the pad (%) | landed (%) |"
    assert rows[2] == "| π<sub>β</sub> | 45.0 | 75 |"
    assert rows[3] == "| Ω<sub>H</sub> = 0 | 15.0 | 50 |"
    assert rows[4] == "| Ω<sub>H</sub> = 1 | — | — |"
