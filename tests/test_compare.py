"""`prefpipe compare`: experiments' summaries in 80 columns, and the params that differ."""

from __future__ import annotations

from typer.testing import CliRunner

from prefpipe.compare import compare_table
from stages.cli import build

S = "reports/metrics/summary/{}.json:{}"


def _record(name: str, profile: str, seeds: list[int], lunar: float) -> dict:
    return {
        "Experiment": name,
        "rev": "abc1234",
        "Created": "04:00 AM",
        "profile": profile,
        "seeds": seeds,
        "omegas": [0.0, 1.0],
        S.format("lunar", "pi_beta"): lunar,
        S.format("lunar", "wH0.0"): 30.0,
        S.format("lunar", "wH1.0"): 71.8,
        S.format("lunar", "hv"): 1.733,
        S.format("hopper", "pi_beta"): 1.33,
        "data/baseline/lunar-0": "4111049745469de5ed75a65bfc2ef434.dir",
    }


def test_one_row_per_experiment_and_task_and_the_params_that_differ() -> None:
    text = compare_table(
        [_record("workspace", "default", [0], 34.2), _record("paper", "paper", [0, 1, 2], 12.5)]
    )
    lines = text.splitlines()
    assert all(len(line) <= 80 for line in lines)
    assert lines[0].split() == ["experiment", "profile", "task", "π_β", "Ω_H=0", "Ω_H=1", "hv"]
    assert lines[1].split() == ["workspace", "default", "hopper", "1.33", "-", "-", "-"]
    assert lines[2].split() == ["workspace", "default", "lunar", "34.2", "30", "71.8", "1.733"]
    assert lines[4].split()[:4] == ["paper", "paper", "lunar", "12.5"]
    assert "params that differ:" in lines
    assert "  profile: workspace: default, paper: paper" in lines
    assert "  seeds: workspace: [0], paper: [0, 1, 2]" in lines
    assert not any(line.startswith("  omegas") or "data/" in line for line in lines)


def test_the_command_reads_this_repositorys_workspace() -> None:
    r = CliRunner().invoke(build(["compare"]), ["compare"])
    assert r.exit_code == 0, r.output
    rows = [line.split() for line in r.output.splitlines()[1:] if line.startswith("workspace")]
    assert {row[2] for row in rows} == {"lunar", "hopper", "social_nav"}
    assert all(len(line) <= 80 for line in r.output.splitlines())
