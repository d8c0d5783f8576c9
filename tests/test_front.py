"""The trade-off front: non-dominated sets, hypervolume and the which-Omega table, on points
worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from prefpipe.report.front import (
    front_rows,
    hypervolume,
    nondominated,
    relative,
    task_front,
)
from prefpipe.report.inputs import TaskInputs

# pi_beta A, dominated by B; C and D tie; E is dominated by C; F by B (same x, lower y)
POINTS = [(1.0, 1.0), (1.1, 1.2), (0.8, 1.5), (0.8, 1.5), (0.7, 1.4), (1.1, 1.0)]


def test_nondominated_keeps_ties_and_drops_a_dominated_pi_beta() -> None:
    assert nondominated(POINTS).tolist() == [False, True, True, True, False, False]
    assert nondominated([]).tolist() == []


def test_hypervolume_by_hand() -> None:
    # B's box 1.1 x 1.2 = 1.32, plus C's strip above it: 0.8 x (1.5 - 1.2) = 0.24
    assert hypervolume(POINTS[1:]) == pytest.approx(1.56)
    assert hypervolume([(1.0, 1.0)]) == pytest.approx(1.0)  # pi_beta alone
    assert hypervolume([(-0.5, 3.0)]) == 0.0  # below the reference on one objective
    assert hypervolume([]) == 0.0


def test_relative_to_pi_beta() -> None:
    assert relative(90.0, 100.0) == pytest.approx(0.9)
    assert relative(-120.0, -100.0) == pytest.approx(0.8)  # 20% worse than a negative base
    assert relative(5.0, 0.0) is None


def _inputs(base: list, omegas: dict[float, list]) -> TaskInputs:
    """A lunar task whose evaluate metrics are (env return, metric) per seed (None: not run)."""

    def m(p: tuple[float, float] | None) -> dict | None:
        return None if p is None else {"env_return_mean": p[0], "metric": p[1]}

    n = len(base)
    return TaskInputs(
        task="lunar",
        seeds=tuple(range(n)),
        omegas=tuple(omegas),
        per_seed={"evaluate_baseline": [m(p) for p in base]},
        per_task={},
        per_omega={"evaluate": {h: [m(p) for p in ps] for h, ps in omegas.items()}},
    )


SWEEP = {
    0.0: [(100.0, 10.0), (180.0, 20.0)],  # relative: (1, 1), (0.9, 1)
    0.5: [(95.0, 13.0), (190.0, 24.0)],  # (0.95, 1.3), (0.95, 1.2)
    1.0: [(85.0, 16.0), (150.0, 30.0)],  # (0.85, 1.6), (0.75, 1.5)
}


def test_task_front_hypervolume_and_which_omega_by_hand() -> None:
    f = task_front(_inputs([(100.0, 10.0), (200.0, 20.0)], SWEEP))
    # seed 0: 1 x 1 + 0.95 x 0.3 + 0.85 x 0.3 = 1.54; seed 1: (0.9, 1) is dominated by
    # (0.95, 1.2): 0.95 x 1.2 + 0.75 x 0.3 = 1.365
    hv = f["hv"]
    assert hv["per_seed"] == pytest.approx([1.54, 1.365])
    half = stats.t.ppf(0.975, 1) * np.std([1.54, 1.365], ddof=1) / math.sqrt(2)
    iv = hv["interval"]
    assert iv["mean"] == pytest.approx(1.4525) and iv["n"] == 2
    assert (iv["low"], iv["high"]) == pytest.approx((1.4525 - half, 1.4525 + half))
    # means: pi_beta (150, 15), Omega_H 0 (140, 15) is dominated by it, 0.5 (142.5, 18.5)
    # and 1 (117.5, 23) are not
    flags = {p["omega_human"]: p["nondominated"] for p in f["points"]}
    assert flags == {None: True, 0.0: False, 0.5: True, 1.0: True}
    # kept share, mean of the seeds' pairs: 0.95, 0.95, 0.8 (the boundary counts); metric 15,
    # 18.5, 23: keep 95% and 90% -> Omega_H 0.5, keep 80% -> Omega_H 1
    which = {w["keep"]: w["choice"] for w in f["which"]}
    assert which[0.95]["omega_human"] == 0.5 and which[0.9]["omega_human"] == 0.5
    assert which[0.8]["omega_human"] == 1.0
    assert which[0.8]["kept"]["mean"] == pytest.approx(0.8)
    assert which[0.8]["gain"]["mean"] == pytest.approx((1.6 + 1.5) / 2)
    rows = front_rows(f)
    assert [r["policy"] for r in rows] == ["pi_beta", "omega_h=0", "omega_h=0.5", "omega_h=1"]
    assert rows[2]["baseline"] == pytest.approx(142.5) and rows[2]["nondominated"] == 1


def test_no_omega_keeps_enough_and_a_seed_without_pi_beta() -> None:
    sweep = {0.5: [(50.0, 20.0), (60.0, 30.0)], 1.0: [(40.0, 30.0), None]}
    f = task_front(_inputs([(100.0, 10.0), None], sweep))
    # seed 1 has no pi_beta: no hypervolume there, one seed left, no interval
    assert f["hv"]["per_seed"][1] is None
    # seed 0: (0.5, 2) and (0.4, 3): 0.5 x 2 + 0.4 x 1 = 1.4
    assert f["hv"]["per_seed"][0] == pytest.approx(1.4)
    assert f["hv"]["interval"]["n"] == 1 and f["hv"]["interval"]["low"] is None
    assert all(w["choice"] is None for w in f["which"])  # keeps 50% at most
