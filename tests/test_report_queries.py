"""The queries-to-level table (the paper's Q3) on curves whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from prefpipe.report.queries import (
    QueriesSpec,
    curve_by_queries,
    queries_table,
    queries_to_level,
    return_floor,
    seed_level,
)


def curve(metric: list[float], env_return: list[float] | float, queries: list[int]) -> pd.DataFrame:
    n = len(metric)
    env = [env_return] * n if isinstance(env_return, float) else env_return
    return pd.DataFrame(
        {"step": np.arange(n) * 100 + 100, "metric": metric, "env_return": env, "queries": queries}
    )


def test_queries_to_level_is_the_first_episode_at_the_level_with_the_return_kept() -> None:
    c = curve([0, 0, 1, 1, 2, 2, 2], [10, 10, 10, 10, 1, 10, 10], [0, 10, 20, 30, 40, 50, 60])
    # window 1: metric >= 2 first at row 4, but its return 1 is below 5; row 5 has both
    assert queries_to_level(c, 2.0, 5.0, 1) == 50
    # window 2: rolling metric (1 + 2) / 2 at row 4 is < 2; rows 5 (2, 5.5): 5.5 >= 5
    assert queries_to_level(c, 2.0, 5.0, 2) == 50
    assert queries_to_level(c, 2.0, 10.0, 2) == 60
    assert queries_to_level(c, 3.0, 0.0, 1) is None


def test_queries_to_level_sorts_by_step_first() -> None:
    c = curve([5, 0], 1.0, [20, 10]).assign(step=[200, 100])  # rows written out of order
    assert queries_to_level(c, 5.0, 0.0, 1) == 20


def test_return_floor_keeps_a_share_of_positive_and_negative_returns() -> None:
    assert return_floor(200.0, 0.8) == pytest.approx(160.0)
    assert return_floor(-50.0, 0.8) == pytest.approx(-60.0)


def test_seed_level_is_a_share_of_the_tail_gain_and_none_without_one() -> None:
    spec = QueriesSpec(level=0.5, keep=0.8, window=2)
    base = curve([9, 9, 1, 3], [0, 0, 100, 100.0], [0, 0, 0, 0])  # tail: metric 2, return 100
    top = curve([0, 0, 6, 6], 50.0, [300, 300, 320, 340])  # tail metric 6
    lv = seed_level(base, top, spec)
    assert lv is not None
    assert (lv.base, lv.top, lv.level, lv.min_return) == pytest.approx((2, 6, 4, 80))
    assert seed_level(base, curve([0, 0, 1, 2], 50.0, [0] * 4), spec) is None  # 1.5 < 2
    assert seed_level(None, top, spec) is None


def test_queries_table_reports_per_seed_and_an_interval_only_when_all_reached() -> None:
    spec = QueriesSpec(level=1.0, keep=0.0, window=1)
    base = [curve([0.0], 1.0, [0]), curve([0.0], 1.0, [0])]
    boot = [curve([0, 1, 2], 1.0, [300, 310, 320]), curve([0, 2, 2], 1.0, [300, 330, 340])]
    scratch = [curve([0, 1, 2], 1.0, [100, 500, 900]), curve([0, 1, 1], 1.0, [100, 700, 1400])]
    table = queries_table(
        [0, 1], base, {"boot": boot, "scratch": scratch, "none": [None] * 2}, "boot", spec
    )
    assert [lv["level"] for lv in table["levels"]] == [2.0, 2.0]
    b = table["variants"]["boot"]
    assert b["per_seed"] == [320, 330] and b["reached"] == 2
    assert b["mean"] == pytest.approx(325.0)
    assert b["low"] < 325.0 < b["high"]
    s = table["variants"]["scratch"]
    assert s["per_seed"] == [900, None] and s["reached"] == 1
    assert s["mean"] is None and s["budget"] == [900, 1400]
    assert table["variants"]["none"] is None


def test_queries_table_summarises_only_the_seeds_a_variant_ran() -> None:
    spec = QueriesSpec(level=1.0, keep=0.0, window=1)
    base = [curve([0.0], 1.0, [0])] * 3
    boot = [
        curve([0, 2], 1.0, [300, 320]),
        curve([0, 2], 1.0, [300, 340]),
        curve([0, 2], 1.0, [300, 360]),
    ]
    other = [curve([0, 2], 1.0, [300, 310]), None, curve([0, 2], 1.0, [300, 330])]
    v = queries_table([0, 1, 2], base, {"boot": boot, "other": other}, "boot", spec)["variants"]
    o = v["other"]
    assert o["ran"] == [True, False, True] and o["per_seed"] == [310, None, 330]
    assert o["seeds"] == 2 and o["reached"] == 2  # seed 1 not run: not counted as not reached
    assert o["mean"] == pytest.approx(320.0) and o["low"] < 320.0 < o["high"]
    assert v["boot"]["ran"] == [True] * 3 and v["boot"]["seeds"] == 3


def test_curve_by_queries_steps_each_seed_and_bands_over_seeds() -> None:
    a = curve([0, 2, 4], 1.0, [0, 10, 20])
    b = curve([2, 4, 6], 1.0, [0, 10, 20])
    got = curve_by_queries([a, b, None], "metric", window=1, points=3)
    assert got is not None
    grid, mean, low, high = got
    np.testing.assert_allclose(grid, [0, 10, 20])
    np.testing.assert_allclose(mean, [1, 3, 5])
    assert np.all(low < mean) and np.all(mean < high)
    one = curve_by_queries([a], "metric", window=1, points=5)
    assert one is not None
    # between 0 and 10 queries the seed's value is that of its episode at 0 queries
    np.testing.assert_allclose(one[1], [0, 0, 2, 2, 4])
    assert curve_by_queries([None], "metric", 1) is None


@pytest.mark.parametrize(("kw", "match"), [({"level": 0.0}, "level"), ({"window": 0}, "window")])
def test_queries_spec_rejects_bad_options(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        QueriesSpec(**kw)
