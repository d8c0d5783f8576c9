"""Stage commands fed damaged artifacts: one line naming the file, a non-zero exit, no output.

Every artifact type a stage reads (rollouts npz, queries and labels tables, reward model .pt),
each damaged four ways: cut short, emptied, laced with NaN, and of the wrong dtype.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from tests.stages.conftest import run


def _truncate(path: Path, out: Path) -> None:
    out.write_bytes(path.read_bytes()[: max(path.stat().st_size // 2, 1)])


def _empty(path: Path, out: Path) -> None:
    out.write_bytes(b"")


def _npz(path: Path, out: Path, change: Callable[[dict[str, np.ndarray]], None]) -> None:
    with np.load(path) as z:
        fields = {k: z[k].copy() for k in z.files}
    change(fields)
    with out.open("wb") as f:
        np.savez(f, **fields)


def _table(path: Path, out: Path, change: Callable[[pd.DataFrame], pd.DataFrame]) -> None:
    change(pd.read_parquet(path)).to_parquet(out, index=False)


def _model(path: Path, out: Path, change: Callable[[torch.Tensor], torch.Tensor]) -> None:
    blob = torch.load(path, weights_only=True)
    key = next(iter(blob["state_dict"]))
    blob["state_dict"][key] = change(blob["state_dict"][key])
    torch.save(blob, out)


def _set(col: str, value: object) -> Callable[[pd.DataFrame], pd.DataFrame]:
    def change(df: pd.DataFrame) -> pd.DataFrame:
        if isinstance(value, str):  # a text column, as a hand edit or another tool leaves it
            df = df.astype({col: str})
        df.loc[df.index[1], col] = value
        return df

    return change


def _nan_obs(f: dict[str, np.ndarray]) -> None:
    f["obs"][3, 0] = np.nan


def _str_obs(f: dict[str, np.ndarray]) -> None:
    f["obs"] = f["obs"].astype(str)


CORRUPT = {
    "rollouts": {
        "truncated": _truncate,
        "empty": _empty,
        "nan": lambda p, o: _npz(p, o, _nan_obs),
        "dtype": lambda p, o: _npz(p, o, _str_obs),
    },
    "queries": {
        "truncated": _truncate,
        "empty": _empty,
        "nan": lambda p, o: _table(p, o, _set("start_a", np.nan)),
        "dtype": lambda p, o: _table(p, o, _set("episode_b", "x")),
    },
    "labels": {
        "truncated": _truncate,
        "empty": _empty,
        "nan": lambda p, o: _table(p, o, _set("pref_a", np.nan)),
        "dtype": lambda p, o: _table(p, o, _set("pref_b", "left")),
    },
    "reward": {
        "truncated": _truncate,
        "empty": _empty,
        "nan": lambda p, o: _model(p, o, lambda t: torch.full_like(t, float("nan"))),
        "dtype": lambda p, o: _model(p, o, lambda t: t.to(torch.int64)),
    },
}


def _fit_reward(d: Path, inputs: dict[str, Path], out: Path) -> list[object]:
    return [
        "fit-reward", "--params", d / "params.yaml", "--task", "lunar", "--seed", 0,
        "--rollouts", inputs["rollouts"], "--queries", inputs["queries"],
        "--labels", inputs["labels"], "--baseline", d / "baseline",
        "--out", out / "rh.pt", "--out-beta", out / "rb.pt", "--metrics", out / "m.json",
    ]  # fmt: skip


def _sweep(d: Path, inputs: dict[str, Path], out: Path) -> list[object]:
    return [
        "sweep", "--params", d / "params.yaml", "--task", "lunar", "--omega-human", 1.0,
        "--seed", 0, "--baseline", d / "baseline", "--reward", inputs["reward"],
        "--reward-beta", d / "rb.pt",
        "--rollouts", inputs["rollouts"], "--queries", inputs["queries"],
        "--labels", inputs["labels"], "--out", out / "sweep", "--curve", out / "c.tsv",
        "--metrics", out / "m.json",
    ]  # fmt: skip


def _make_queries(d: Path, inputs: dict[str, Path], out: Path) -> list[object]:
    return [
        "make-queries", "--params", d / "params.yaml", "--task", "lunar", "--seed", 0,
        "--rollouts", inputs["rollouts"], "--out", out / "q.parquet", "--metrics", out / "m.json",
    ]  # fmt: skip


CASES = [
    ("make-queries", _make_queries, "rollouts"),
    ("fit-reward", _fit_reward, "rollouts"),
    ("fit-reward", _fit_reward, "queries"),
    ("fit-reward", _fit_reward, "labels"),
    ("sweep", _sweep, "reward"),
]


@pytest.mark.parametrize("how", ["truncated", "empty", "nan", "dtype"])
@pytest.mark.parametrize(
    ("stage", "args", "artifact"), CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES]
)
def test_a_damaged_input_is_one_error_and_writes_nothing(
    pipeline: Path, tmp_path: Path, stage: str, args, artifact: str, how: str
) -> None:
    d = pipeline
    good = {
        "rollouts": d / "r.npz",
        "queries": d / "q.parquet",
        "labels": d / "labels" / "labels.parquet",
        "reward": d / "rh.pt",
    }
    bad = tmp_path / "in" / f"bad_{artifact}{good[artifact].suffix}"
    bad.parent.mkdir()
    CORRUPT[artifact][how](good[artifact], bad)
    out = tmp_path / "out"
    out.mkdir()
    res = run(*args(d, {**good, artifact: bad}, out))
    assert res.exit_code != 0, res.output
    errors = [line for line in res.output.splitlines() if line.startswith("Error:")]
    assert len(errors) == 1 and str(bad) in errors[0], res.output
    assert "Traceback" not in res.output
    assert list(out.iterdir()) == [], "a failed stage wrote output"
    shutil.rmtree(tmp_path / "in")
