"""Atomic outputs: a killed stage leaves nothing that looks whole, and its leftovers go."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from prefpipe.io import atomic_path, remove_leftovers, write_metrics


def test_a_failed_write_leaves_the_previous_output(tmp_path: Path) -> None:
    out = tmp_path / "out.txt"
    out.write_text("previous")
    with pytest.raises(RuntimeError), atomic_path(out) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert out.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_leftovers_of_a_killed_save_are_removed_at_the_next_save(tmp_path: Path) -> None:
    # What kill -9 inside atomic_path leaves: a hidden temporary folder next to the output.
    (tmp_path / ".policy.ab3_x9Zq.tmp").mkdir()
    (tmp_path / ".policy.ab3_x9Zq.tmp" / "weights.pt").write_bytes(b"half")
    (tmp_path / ".policy.zzzzzzzz.tmp").write_text("half")
    keep = [tmp_path / ".policy.x.abcdefgh.tmp", tmp_path / ".other.abcdefgh.tmp"]
    for k in keep:  # another output's leftovers, or not mkstemp's pattern: not ours to remove
        k.write_text("x")
    with atomic_path(tmp_path / "policy") as tmp:
        tmp.mkdir()
        (tmp / "weights.pt").write_bytes(b"whole")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["policy", *(k.name for k in keep)])
    assert (tmp_path / "policy" / "weights.pt").read_bytes() == b"whole"
    assert remove_leftovers(tmp_path / "policy") == []


def test_metrics_json_has_no_nan(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    write_metrics({"a": float("nan"), "b": {"c": np.float32(1.5), "d": float("inf")}}, path)
    assert json.loads(path.read_text()) == {"a": None, "b": {"c": 1.5, "d": None}}
