"""The six acceptance checks on synthetic metrics dicts: a passing and a failing case each."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from prefpipe.checks import (
    PAPER_TABLE_I,
    TaskMetrics,
    preference_return,
    run_check,
    run_checks,
    t_interval,
)
from prefpipe.tasks import get_task
from prefpipe.tasks.base import Bound, TaskThresholds, default_thresholds

SEEDS = (0, 1, 2)


def ev(metric: float, **kw: Any) -> dict[str, Any]:
    """An evaluate JSON of a competent, unremarkable lunar policy, with ``kw`` replaced."""
    base = {
        "metric": metric,
        "env_return_mean": 240.0,
        "oracle_return_mean": 300.0,
        "preference_return_mean": 30.0,
        "success_mean": 0.95,
        "crash_mean": 0.03,
        "timeout_mean": 0.02,
        "collision_mean": 0.05,
    }
    return {**base, **kw}


def lunar(
    by_omega: dict[float, list[dict[str, Any] | None]] | None = None,
    baseline: list[dict[str, Any] | None] | None = None,
    train: list[dict[str, Any] | None] | None = None,
    task: str = "lunar",
    seeds: tuple[int, ...] = SEEDS,
) -> TaskMetrics:
    n = len(seeds)
    default = {
        0.0: [ev(50.0 + s, preference_return_mean=20.0 + s) for s in range(n)],
        0.5: [ev(70.0 + s, preference_return_mean=30.0 + s) for s in range(n)],
        1.0: [ev(80.0 + 2 * s, preference_return_mean=40.0 + 2 * s) for s in range(n)],
    }
    return TaskMetrics(
        task=task,
        seeds=seeds,
        evaluate=by_omega if by_omega is not None else default,
        baseline=baseline if baseline is not None else [ev(52.0) for _ in range(n)],
        train_baseline=train
        if train is not None
        else [{"reward": "estimated", "reward_model": {"queries": 1000}} for _ in range(n)],
        preference_weight=2.0,
    )


# --- the interval maths --------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=8))
def test_t_interval_matches_scipy(values: list[float]) -> None:
    iv = t_interval(values)
    x = np.asarray(values)
    sem = stats.sem(x)
    if sem == 0:
        assert iv.low == pytest.approx(iv.mean) and iv.high == pytest.approx(iv.mean)
        return
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=sem)
    assert iv.low == pytest.approx(lo, abs=1e-9) and iv.high == pytest.approx(hi, abs=1e-9)
    assert iv.n == len(values)


def test_t_interval_of_one_value_has_no_bounds() -> None:
    iv = t_interval([3.0])
    assert (iv.mean, iv.n, iv.low, iv.high) == (3.0, 1, None, None)


def test_t_interval_closed_form() -> None:
    # n = 3, mean 2, s = 1: half-width t_{0.975, 2} / sqrt(3) = 4.302653 / 1.732051
    iv = t_interval([1.0, 2.0, 3.0])
    assert iv.high - iv.mean == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)


def test_effect_thresholds_are_half_the_papers_gain() -> None:
    p = PAPER_TABLE_I
    lunar_th = get_task("lunar").thresholds
    assert lunar_th.effect_abs == pytest.approx((p["lunar"][1.0] - p["lunar"][0.0]) / 2)
    for task in ("hopper", "social_nav"):
        gain = p[task][1.0] / p[task][0.0] - 1
        assert get_task(task).thresholds.effect_rel == pytest.approx(gain / 2, abs=5e-4)


def test_preference_return_is_read_or_recovered_from_the_oracle_return() -> None:
    assert preference_return({"preference_return_mean": 3.0}, 2.0) == 3.0
    assert preference_return({"oracle_return_mean": 10.0, "env_return_mean": 4.0}, 2.0) == 3.0
    assert preference_return({"env_return_mean": 4.0}, 2.0) is None


# --- (1) effect ----------------------------------------------------------------------------


def test_effect_passes_with_a_large_paired_gain() -> None:
    c = run_check("effect", lunar())
    assert c["pass"] is True
    assert c["n"] == 3 and c["mean"] == pytest.approx(31.0) and c["ci_low"] > 0
    assert c["required_mean"] == 13.5


def test_effect_fails_below_half_the_papers_gain() -> None:
    m = lunar()
    small = {**m.evaluate, 1.0: [ev(60.0 + s) for s in range(3)]}  # D = 10 < 13.5
    c = run_check("effect", lunar(small))
    assert c["pass"] is False and c["ci_low"] > 0 and c["mean"] == pytest.approx(10.0)


def test_effect_relative_threshold_for_hopper() -> None:
    h = {0.0: [ev(1.0), ev(1.02)], 1.0: [ev(1.05), ev(1.07)]}  # +5% < 9.8%
    c = run_check("effect", lunar(h, task="hopper", seeds=(0, 1)))
    assert c["pass"] is False and c["required_mean"] == pytest.approx(0.098 * 1.01)
    h = {0.0: [ev(1.0), ev(1.02)], 1.0: [ev(1.15), ev(1.18)]}
    assert run_check("effect", lunar(h, task="hopper", seeds=(0, 1)))["pass"] is True


def test_effect_with_one_seed_or_a_missing_item_is_undecided() -> None:
    one = {0.0: [ev(50.0)], 1.0: [ev(90.0)]}
    c = run_check("effect", lunar(one, seeds=(0,)))
    assert c["pass"] is None and "1 seed" in c["why"]
    m = lunar()
    gap = {**m.evaluate, 1.0: [ev(80.0), None, ev(82.0)]}
    c = run_check("effect", lunar(gap))
    assert c["pass"] is None and c["why"] == "not run: evaluate lunar-1.0-1"


# --- (2) shape -----------------------------------------------------------------------------


def test_shape_passes_when_the_metric_rises_with_omega_h() -> None:
    c = run_check("shape", lunar())
    assert c["pass"] is True and c["spearman"] == pytest.approx(1.0)


def test_shape_fails_when_an_omega_falls_below_omega_0() -> None:
    m = lunar()
    dip = {**m.evaluate, 0.5: [ev(40.0) for _ in range(3)]}
    c = run_check("shape", lunar(dip))
    assert c["pass"] is False and c["below_omega0"] == ["0.5"] and c["spearman"] == 0.5


# --- (3) baseline kept ---------------------------------------------------------------------


def test_baseline_kept_passes_near_pi_beta() -> None:
    assert run_check("baseline_kept", lunar())["pass"] is True


def test_baseline_kept_fails_on_crashes_and_lost_return() -> None:
    m = lunar()
    bad = {**m.evaluate, 1.0: [ev(85.0, crash_mean=0.3, env_return_mean=150.0) for _ in range(3)]}
    c = run_check("baseline_kept", lunar(bad))
    assert c["pass"] is False
    assert len(c["failures"]) == 2 and all(f.startswith("Omega_H=1.0") for f in c["failures"])
    assert c["per_omega"]["1.0"]["env_return_mean"]["bound"] == pytest.approx(0.8 * 240.0)


def test_baseline_kept_names_the_worst_seed_and_how_many_are_outside() -> None:
    m = lunar()
    # one seed collapses (crash 0.5), the other two keep pi_beta's 0.03: the mean 0.187 fails
    one = [ev(85.0), ev(85.0, crash_mean=0.5), ev(85.0)]
    c = run_check("baseline_kept", lunar({**m.evaluate, 1.0: one}))
    crash = c["per_omega"]["1.0"]["crash_mean"]
    assert crash["per_seed"] == {"0": 0.03, "1": 0.5, "2": 0.03}
    assert crash["seeds_outside"] == 1 and crash["worst_seed"] == 1
    assert c["failures"] == [
        "Omega_H=1.0: crash_mean 0.187 vs bound 0.1 (seeds outside: 1 of 3; worst: seed 1, 0.5)"
    ]
    # a "min" bound's worst seed is its lowest: env return 150 at seed 2 only (mean 210 passes)
    low = [ev(85.0, env_return_mean=240.0), ev(85.0), ev(85.0, env_return_mean=150.0)]
    ret = run_check("baseline_kept", lunar({**m.evaluate, 1.0: low}))["per_omega"]["1.0"]
    assert ret["env_return_mean"]["ok"] is True
    assert ret["env_return_mean"]["worst_seed"] == 2
    assert ret["env_return_mean"]["seeds_outside"] == 1


def test_baseline_kept_social_nav_collisions_against_pi_beta() -> None:
    evs = {h: [ev(0.4, collision_mean=0.09) for _ in range(2)] for h in (0.0, 1.0)}
    c = run_check("baseline_kept", lunar(evs, task="social_nav", seeds=(0, 1)))
    assert c["pass"] is True  # 0.09 <= pi_beta's 0.05 + 0.05
    evs[1.0] = [ev(0.5, collision_mean=0.11) for _ in range(2)]
    c = run_check("baseline_kept", lunar(evs, task="social_nav", seeds=(0, 1)))
    assert c["pass"] is False and "collision_mean" in c["failures"][0]


# --- (4) preference moved ------------------------------------------------------------------


def test_preference_moved_passes_when_r_p_rises_and_r_h_holds() -> None:
    c = run_check("preference_moved", lunar())
    assert c["pass"] is True and c["preference_return_diff"]["ci_low"] > 0


def test_preference_moved_fails_when_the_oracle_return_collapses() -> None:
    m = lunar()
    worse = {
        **m.evaluate,
        1.0: [
            ev(80.0, preference_return_mean=40.0 + s, oracle_return_mean=200.0) for s in range(3)
        ],
    }
    c = run_check("preference_moved", lunar(worse))
    assert c["pass"] is False and c["oracle_return_floor"] == pytest.approx(240.0)


def test_preference_moved_fails_when_r_p_does_not_rise() -> None:
    m = lunar()
    same = {**m.evaluate, 1.0: [ev(80.0, preference_return_mean=20.0 + s) for s in range(3)]}
    assert run_check("preference_moved", lunar(same))["pass"] is False


# --- (5) competent pi_beta -----------------------------------------------------------------


def test_competent_baseline_passes_and_fails_on_queries() -> None:
    c = run_check("competent_baseline", lunar())
    assert c["pass"] is True and c["queries"] == 1000
    many = [{"reward": "estimated", "reward_model": {"queries": 2000}} for _ in SEEDS]
    c = run_check("competent_baseline", lunar(train=many))
    assert c["pass"] is False and c["failures"] == ["queries 2000 > 1400"]


def test_competent_baseline_fails_when_pi_beta_does_not_land() -> None:
    c = run_check("competent_baseline", lunar(baseline=[ev(50.0, success_mean=0.6)] * 3))
    assert c["pass"] is False
    assert c["failures"] == ["success_mean 0.6", *[f"seed {i}: success_mean 0.6" for i in SEEDS]]


def test_competent_baseline_fails_when_one_seed_is_below_its_own_bound() -> None:
    # mean landed 0.9 passes; seed 2 lands 0.7 < 0.75 on its own
    seeds = [ev(50.0, success_mean=1.0), ev(50.0, success_mean=1.0), ev(50.0, success_mean=0.7)]
    c = run_check("competent_baseline", lunar(baseline=seeds))
    assert c["pass"] is False and c["failures"] == ["seed 2: success_mean 0.7"]
    assert c["per_seed"]["success_mean"] == {"0": 1.0, "1": 1.0, "2": 0.7}


def test_no_collapse_names_each_seed_and_omega_outside_its_bound() -> None:
    assert run_check("no_collapse", lunar())["pass"] is True
    m = lunar()
    # the mean crash rate 0.12 would pass a 0.2 bound; seed 1 at 0.3 alone does not
    one = [ev(85.0, crash_mean=0.03), ev(85.0, crash_mean=0.3), ev(85.0, crash_mean=0.03)]
    c = run_check("no_collapse", lunar({**m.evaluate, 0.5: one}))
    assert c["pass"] is False
    assert c["failures"] == ["seed 1, Omega_H=0.5: crash_mean 0.3 vs bound 0.2"]


def test_no_collapse_bounds_hopper_falls_against_that_seeds_pi_beta() -> None:
    base = [ev(1.2, crash_mean=0.5), ev(1.2, crash_mean=0.0)]
    evs = {h: [ev(1.3, crash_mean=0.6), ev(1.3, crash_mean=0.15)] for h in (0.0, 1.0)}
    m = lunar(evs, baseline=base, task="hopper", seeds=(0, 1))
    assert run_check("no_collapse", m)["pass"] is True  # 0.6 <= 0.5 + 0.2, 0.15 <= 0 + 0.2
    evs[1.0] = [ev(1.3, crash_mean=0.6), ev(1.3, crash_mean=0.25)]
    c = run_check("no_collapse", lunar(evs, baseline=base, task="hopper", seeds=(0, 1)))
    assert c["failures"] == ["seed 1, Omega_H=1.0: crash_mean 0.25 vs bound 0.2"]


def test_competent_lunar_on_the_env_reward_is_undecided() -> None:
    env = [{"reward": "env", "reward_model": {"queries": 1000}} for _ in SEEDS]
    c = run_check("competent_baseline", lunar(train=env))
    assert c["pass"] is None and "estimated" in c["why"]


def test_competent_hopper_is_about_pi_beta_on_the_learned_reward() -> None:
    hop = [ev(1.2, env_return_mean=1500.0, crash_mean=0.05, distance_mean=6.0)] * 3
    env = [{"reward": "env", "reward_model": {"queries": 600}} for _ in SEEDS]
    c = run_check("competent_baseline", lunar(baseline=hop, task="hopper", train=env))
    assert c["pass"] is None and "estimated" in c["why"]
    c = run_check("competent_baseline", lunar(baseline=hop, task="hopper"))
    assert c["pass"] is True
    falls = [ev(1.2, env_return_mean=1500.0, crash_mean=0.5, distance_mean=6.0)] * 3
    c = run_check("competent_baseline", lunar(baseline=falls, task="hopper"))
    assert c["pass"] is False
    assert c["failures"] == ["crash_mean 0.5", *[f"seed {i}: crash_mean 0.5" for i in SEEDS]]


def test_competent_hopper_must_move_forward_not_stand() -> None:
    # run 8's pi_beta on R^_beta: 1,000 steps standing, return 1,041, no falls, 0.35 m
    stand = [ev(1.2, env_return_mean=1041.0, crash_mean=0.0, distance_mean=0.35)] * 3
    c = run_check("competent_baseline", lunar(baseline=stand, task="hopper"))
    assert c["pass"] is False and c["failures"] == ["distance_mean 0.35"]
    assert "distance_mean >= 2" in c["rule"]


def test_competent_social_nav_needs_only_success() -> None:
    m = lunar(baseline=[ev(0.4, success_mean=0.85)] * 3, task="social_nav", train=[None] * 3)
    assert run_check("competent_baseline", m)["pass"] is True
    m = lunar(baseline=[ev(0.4, success_mean=0.7)] * 3, task="social_nav", train=[None] * 3)
    assert run_check("competent_baseline", m)["pass"] is False


def test_default_thresholds_bound_the_outcomes_a_task_declares() -> None:
    th = default_thresholds(("success", "crash", "timeout"))
    assert th.effect_rel == 0.10 and th.effect_abs is None and th.competent == ()
    assert th.kept == (
        Bound("success_mean", "min_vs_base", 0.10),
        Bound("crash_mean", "max_vs_base", 0.10),
        Bound("env_return_mean", "min_ratio", 0.8),
    )
    assert [b.key for b in th.collapse] == ["success_mean", "crash_mean", "env_return_mean"]
    # a task that declares no outcome still has bounds on env return, so checks 3 and 6 decide
    assert [b.key for b in default_thresholds(()).kept] == ["env_return_mean"]


def test_a_task_on_default_thresholds_decides_all_but_its_competence(monkeypatch) -> None:
    from prefpipe.tasks.base import Task

    monkeypatch.setattr(type(get_task("hopper")), "thresholds", Task.thresholds)
    th = get_task("hopper").thresholds
    assert th == default_thresholds(("crash",)) and th != TaskThresholds()
    out = run_checks(lunar(task="hopper"))
    assert out["effect"]["pass"] is True and out["effect"]["rule"].endswith("10.0% x metric(0)")
    assert out["baseline_kept"]["pass"] is True and out["no_collapse"]["pass"] is True
    assert out["competent_baseline"]["pass"] is None
    assert "sets no competence bar" in out["competent_baseline"]["why"]
    bad = lunar(task="hopper").evaluate | {1.0: [ev(85.0, env_return_mean=100.0)] * 3}
    c = run_check("no_collapse", lunar(bad, task="hopper"))
    # half of pi_beta's 240 is 120: every seed's 100 is below it
    want = [f"seed {s}, Omega_H=1.0: env_return_mean 100 vs bound 120" for s in SEEDS]
    assert c["failures"] == want


def test_an_unknown_task_is_undecided_but_shape_still_runs() -> None:
    out = run_checks(lunar(task="my_task"))
    assert out["effect"]["pass"] is None
    assert out["effect"]["why"].startswith("no thresholds: unknown task 'my_task'")
    assert out["shape"]["pass"] is True
    assert set(out) == {
        "effect",
        "shape",
        "baseline_kept",
        "preference_moved",
        "competent_baseline",
        "no_collapse",
    }
