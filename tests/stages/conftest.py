"""The smoke pipeline's first stages, run once per module through the real Typer commands."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from stages.cli import build
from tests.conftest import smoke_config

# Wide enough that Typer's error panel does not wrap long tmp paths.
runner = CliRunner(env={"COLUMNS": "400", "TERMINAL_WIDTH": "400"})


def run(*args: str):
    argv = [str(a) for a in args]
    return runner.invoke(build(argv), argv)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("stages")
    params = smoke_config()
    params["tasks"] = ["lunar"]  # the chain below runs one task; the e2e test runs them all
    params["scratch"]["tasks"] = ["lunar"]  # a subset of tasks
    (d / "params.yaml").write_text(yaml.safe_dump(params))
    return d


@pytest.fixture(scope="module")
def pipeline(workdir: Path) -> Path:
    d, p = workdir, workdir / "params.yaml"
    (d / "human").mkdir()
    steps = [
        (
            "train-baseline",
            "--task",
            "lunar",
            "--seed",
            0,
            "--out",
            d / "baseline",
            "--curve",
            d / "bc.tsv",
            "--metrics",
            d / "m_base.json",
        ),
        (
            "sample-rollouts",
            "--task",
            "lunar",
            "--baseline",
            d / "baseline",
            "--out",
            d / "r.npz",
            "--metrics",
            d / "m_roll.json",
        ),
        (
            "make-queries",
            "--task",
            "lunar",
            "--seed",
            0,
            "--rollouts",
            d / "r.npz",
            "--out",
            d / "q.parquet",
            "--metrics",
            d / "m_q.json",
        ),
        (
            "label",
            "make",
            "--task",
            "lunar",
            "--seed",
            0,
            "--rollouts",
            d / "r.npz",
            "--queries",
            d / "q.parquet",
            "--human",
            d / "human",
            "--hits",
            d / "hits",
            "--out",
            d / "labels",
            "--labels-file",
            "labels.parquet",
            "--metrics",
            d / "m_l.json",
        ),
        (
            "fit-reward",
            "--task",
            "lunar",
            "--seed",
            0,
            "--rollouts",
            d / "r.npz",
            "--queries",
            d / "q.parquet",
            "--labels",
            d / "labels" / "labels.parquet",
            "--baseline",
            d / "baseline",
            "--out",
            d / "rh.pt",
            "--out-beta",
            d / "rb.pt",
            "--metrics",
            d / "m_fit.json",
        ),
    ]
    for args in steps:
        res = run(*args, "--params", p)
        assert res.exit_code == 0, (args[0], res.output)
    return d
