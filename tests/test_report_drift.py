"""The report's drift table: a sweep policy's env return at the end of training against its
start, read from the learning curve."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from prefpipe.report.drift import drift_cell, training_drift


def curve(first: float, last: float, n: int = 60) -> pd.DataFrame:
    """``n`` episodes whose env return goes linearly from ``first`` to ``last``."""
    return pd.DataFrame({"step": np.arange(n) * 100, "env_return": np.linspace(first, last, n)})


def test_a_policy_that_keeps_its_return_is_ok_and_one_that_halves_it_drifted() -> None:
    kept = drift_cell(curve(150.0, 140.0), window=10, keep=0.8)
    assert kept["status"] == "ok" and kept["ratio"] == pytest.approx(kept["last"] / kept["first"])
    lost = drift_cell(curve(150.0, 70.0), window=10, keep=0.8)
    assert lost["status"] == "drifted" and lost["ratio"] < 0.8
    # the means are of the first and last `window` episodes, not of the whole curve
    c = curve(100.0, 100.0)
    c.loc[25:35, "env_return"] = -1000.0  # a dip in the middle changes neither
    assert drift_cell(c, window=10, keep=0.8)["ratio"] == pytest.approx(1.0)


def test_a_negative_start_asks_for_not_much_worse() -> None:
    # first about -100: the floor is first - 0.2 |first|, about -120 (a ratio reads it backwards)
    ok = drift_cell(curve(-100.0, -110.0), window=5, keep=0.8)
    assert ok["status"] == "ok" and ok["ratio"] is None
    assert ok["floor"] == pytest.approx(1.2 * ok["first"])
    assert ok["floor"] == pytest.approx(-120, abs=1)
    assert drift_cell(curve(-100.0, -200.0), window=5, keep=0.8)["status"] == "drifted"


def test_missing_and_short_curves_are_named_not_guessed() -> None:
    assert drift_cell(None, 20, 0.8) == {"status": "not run"}
    assert drift_cell(curve(1.0, 1.0, n=39), 20, 0.8) == {"status": "short", "episodes": 39}


def test_training_drift_counts_drifted_items_per_omega_and_seed() -> None:
    curves = {
        1.0: [curve(150.0, 150.0), curve(150.0, 60.0)],
        0.0: [curve(150.0, 150.0), None],
    }
    d = training_drift((3, 4), curves, window=10, keep=0.8)
    assert [r["omega_human"] for r in d["rows"]] == [0.0, 1.0]
    assert [c["status"] for c in d["rows"][1]["cells"]] == ["ok", "drifted"]
    assert d["rows"][0]["cells"][1] == {"status": "not run"}
    assert d["drifted"] == 1 and d["seeds"] == [3, 4]
