"""The B-Pref simulated teachers: each one's statistics against its definition."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from prefpipe.config import ParamsError, params_from_dict
from prefpipe.data import DataError, Segments
from prefpipe.human.answers import PREFER_A, PREFER_B, TIE
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.oracles import heuristic_for, oracle_for, teacher_from, teachers_for
from prefpipe.report.inputs import TaskInputs
from prefpipe.report.tables import table_two
from prefpipe.tasks import get_task
from prefpipe.teachers import Teacher, label_shares, return_margin
from tests.conftest import make_rollouts

LUNAR = get_task("lunar")
N_FEAT = len(LUNAR.feature_names)


def _segments(rewards: np.ndarray, features: np.ndarray | None = None) -> Segments:
    q, k = rewards.shape
    return Segments(
        obs_act=np.zeros((q, k, 10), np.float32),
        mask=np.ones((q, k), np.float32),
        env_reward=rewards.astype(np.float32),
        features=np.zeros((q, k, N_FEAT), np.float32) if features is None else features,
    )


def _const(q: int, total: float, k: int = 4) -> Segments:
    """``q`` segments of ``k`` steps, each returning ``total``."""
    return _segments(np.full((q, k), total / k))


def _teacher(**fields: object) -> Teacher:
    base: dict = {
        "preference_weight": 0.0, "beta": None, "gamma": 1.0, "mistake": 0.0,
        "skip_threshold": -math.inf, "equal_threshold": 0.0,
    }  # fmt: skip
    return Teacher(LUNAR, **{**base, **fields})


def _share(labels: np.ndarray, which: tuple[float, float]) -> float:
    return float(np.all(labels == np.asarray(which, np.float32), axis=1).mean())


def _today(
    oracle_w: float, error: float, tie: float, a: Segments, b: Segments, rng: np.random.Generator
) -> np.ndarray:
    """The synthetic oracle's algorithm as it was before the teachers (a copy, not a call)."""

    def ret(seg: Segments) -> np.ndarray:
        r = seg.env_reward
        if oracle_w:
            r = r + oracle_w * LUNAR.preference_reward(seg.features) * seg.mask
        return r.sum(axis=1)

    diff = ret(a) - ret(b)
    labels = np.where((diff > 0)[:, None], PREFER_A, PREFER_B).astype(np.float32)
    labels[np.abs(diff) < tie] = TIE
    flip = (rng.random(len(diff)) < error) & (labels[:, 0] != 0.5)
    labels[flip] = labels[flip][:, ::-1]
    return labels


# --- the default teacher is today's oracle -------------------------------------------------


def test_the_oracle_teacher_gives_exactly_todays_labels(smoke_params) -> None:
    rng = np.random.default_rng(0)
    rollouts = make_rollouts(rng, n_feat=N_FEAT)
    q, k = 5000, 6
    feats = rng.normal(size=(2, q, k, N_FEAT)).astype(np.float32)
    a = _segments(rng.normal(size=(q, k)), feats[0])
    b = _segments(rng.normal(size=(q, k)), feats[1])
    b.mask[: q // 3, k // 2 :] = 0  # some absorbing steps
    b.env_reward[: q // 3, k // 2 :] = 0
    cfg = smoke_params.task_config("lunar")
    teacher = oracle_for(
        resolve_task(smoke_params, "lunar"), smoke_params, baseline=False, rollouts=rollouts
    )
    assert smoke_params.label.teacher == "oracle" and isinstance(teacher, Teacher)
    mine = teacher.label(a, b, np.random.default_rng(7))
    ref = _today(cfg.preference_weight, 0.1, cfg.tie_threshold, a, b, np.random.default_rng(7))
    np.testing.assert_array_equal(mine, ref)
    assert 0 < _share(mine, TIE) < 1  # the tie threshold is in play
    old = Teacher.oracle(LUNAR, cfg.preference_weight, 0.1, cfg.tie_threshold)
    np.testing.assert_array_equal(mine, old.label(a, b, np.random.default_rng(7)))


def test_the_baseline_heuristic_is_unchanged(smoke_params) -> None:
    baseline = oracle_for(resolve_task(smoke_params, "lunar"), smoke_params, baseline=True)
    assert baseline == Teacher.oracle(LUNAR, 0.0, 0.0, 0.0, name="baseline heuristic")
    with pytest.raises(ValueError, match="needs the rollouts"):
        oracle_for(resolve_task(smoke_params, "lunar"), smoke_params, baseline=False)


# --- each teacher against its definition ---------------------------------------------------


@pytest.mark.parametrize("gap", [0.0, 0.5, 1.0, 2.5])
@pytest.mark.parametrize("beta", [1.0, 0.4])
def test_stochastic_prefers_a_at_the_sigmoid_of_the_gap(gap: float, beta: float) -> None:
    n = 20_000
    labels = _teacher(beta=beta).label(_const(n, gap), _const(n, 0.0), np.random.default_rng(1))
    p = 1 / (1 + math.exp(-beta * gap))
    se = math.sqrt(p * (1 - p) / n)
    assert abs(_share(labels, PREFER_A) - p) < 4 * se
    assert _share(labels, PREFER_A) + _share(labels, PREFER_B) == 1


def test_rational_teacher_always_prefers_the_higher_return() -> None:
    labels = _teacher().label(_const(100, 0.01), _const(100, 0.0), np.random.default_rng(0))
    assert _share(labels, PREFER_A) == 1


def test_myopic_teacher_prefers_the_late_reward_over_a_larger_early_one() -> None:
    k = 10
    early = np.zeros((1, k))
    early[0, 0] = 1.0  # weighs 0.9^9 = 0.387
    late = np.zeros((1, k))
    late[0, -1] = 0.8  # weighs 1
    a, b = _segments(early), _segments(late)
    rng = np.random.default_rng(0)
    assert tuple(_teacher().label(a, b, rng)[0]) == PREFER_A
    assert tuple(_teacher(gamma=0.9).label(a, b, rng)[0]) == PREFER_B
    # The weights are gamma^(H-1-k): indifferent where 1.0 * 0.9^9 equals the late reward.
    t = _teacher(gamma=0.9)
    late[0, -1] = 0.9**9
    np.testing.assert_allclose(t.discounted_returns(a), t.discounted_returns(_segments(late)))
    np.testing.assert_allclose(t.discounted_returns(a), [0.9**9], rtol=1e-6)


def test_skip_answers_not_comparable_below_the_threshold_only() -> None:
    # Pairs whose better segment returns 0.5, 1.5, 3.0: threshold 1.0 skips the first third.
    best = np.repeat([0.5, 1.5, 3.0], 300)
    a, b = _segments(np.stack([best / 4] * 4, axis=1)), _const(len(best), -2.0)
    labels = _teacher(skip_threshold=1.0).label(a, b, np.random.default_rng(0))
    assert np.all(labels[best < 1.0] == 0)
    assert np.all(labels[best >= 1.0] == np.asarray(PREFER_A, np.float32))
    shares = label_shares(labels, labels)
    assert shares["skipped_share"] == pytest.approx(1 / 3)
    assert shares["answered_share"] == pytest.approx(2 / 3)


def test_equal_ties_gaps_below_the_threshold_and_is_never_flipped() -> None:
    gaps = np.repeat([0.1, 0.4, 0.6, 2.0], 500)
    a = _segments(np.stack([gaps / 4] * 4, axis=1))
    t = _teacher(equal_threshold=0.5, mistake=0.3)
    labels = t.label(a, _const(len(gaps), 0.0), np.random.default_rng(0))
    assert np.all(labels[gaps < 0.5] == 0.5)
    assert _share(labels, TIE) == pytest.approx(0.5)
    strict = labels[gaps > 0.5]
    assert not np.any(strict == 0.5)


@pytest.mark.parametrize("eps", [0.1, 0.3])
def test_mistake_flips_strict_answers_at_its_rate(eps: float) -> None:
    n = 20_000
    rng = np.random.default_rng(3)
    a, b = _segments(rng.normal(size=(n, 5))), _segments(rng.normal(size=(n, 5)))
    truth = _teacher().label(a, b, rng)
    noisy = _teacher(mistake=eps).label(a, b, rng)
    flipped = label_shares(noisy, truth)["flipped_share"]
    assert abs(flipped - eps) < 4 * math.sqrt(eps * (1 - eps) / n)
    assert label_shares(noisy, truth)["agreement"] == pytest.approx(1 - flipped)


def test_label_shares_of_mixed_answers() -> None:
    ref = np.array([PREFER_A, PREFER_A, PREFER_B, TIE, PREFER_B], np.float32)
    got = np.array([PREFER_A, PREFER_B, (0, 0), PREFER_A, TIE], np.float32)
    s = label_shares(got, ref)
    assert s["skipped_share"] == 0.2 and s["tie_share"] == 0.2 and s["answered_share"] == 0.8
    assert s["strict_both"] == 2 and s["agreement"] == 0.5
    assert s["flipped_share"] == pytest.approx(1 / 4)  # 1 of the reference's 4 strict answers
    assert label_shares(got[2:3], ref[2:3])["agreement"] is None


# --- margin and thresholds from params ------------------------------------------------------


def test_margin_is_a_segments_share_of_the_mean_episode_return() -> None:
    r = make_rollouts(np.random.default_rng(0), lengths=(30, 10), terminated=(True, False))
    r = replace(r, env_reward=np.r_[np.full(30, 1.0), np.full(10, 3.0)].astype(np.float32))
    # returns 30 and 30, mean length 20: a 5-step segment returns 7.5 on average
    assert return_margin(r, LUNAR, 0.0, 5) == pytest.approx(7.5)
    none = slice(0, 0)
    empty = replace(
        r, obs=r.obs[none], act=r.act[none], env_reward=r.env_reward[none],
        features=r.features[none], start=r.start[none], length=r.length[none],
        terminated=r.terminated[none], terminal_obs=r.terminal_obs[none],
    )  # fmt: skip
    with pytest.raises(DataError, match="no episode"):
        return_margin(empty, LUNAR, 0.0, 5)


def test_teachers_from_params_scale_their_thresholds_by_the_margin(smoke_params) -> None:
    r = make_rollouts(np.random.default_rng(0), n_feat=N_FEAT)
    cfg = smoke_params.task_config("lunar")
    margin = return_margin(r, LUNAR, cfg.preference_weight, cfg.segment_length)
    rt = resolve_task(smoke_params, "lunar")
    ts = teachers_for(rt, smoke_params, r)
    assert list(ts) == list(smoke_params.label.teachers)
    assert ts["skip"].skip_threshold == pytest.approx(0.1 * margin)
    assert ts["equal"].equal_threshold == pytest.approx(0.1 * abs(margin))
    assert ts["oracle"].equal_threshold == cfg.tie_threshold
    assert ts["oracle"].skip_threshold == -math.inf and ts["myopic"].gamma == 0.9
    assert ts["stochastic"].beta == 1.0 and ts["mistake"].mistake == 0.1
    assert teacher_from(rt, smoke_params, "myopic", margin) == ts["myopic"]
    assert heuristic_for(rt) == Teacher.oracle(
        LUNAR, cfg.preference_weight, 0.0, cfg.tie_threshold, name="heuristic"
    )


# --- invalid params: one clear error each ---------------------------------------------------


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("teacher", "nobody"), r"label.teacher = 'nobody': must be one of label.teachers \("),
        (("myopic", "gamma", 0.0), r"label.teachers.myopic.gamma = 0.0: must be in \(0, 1\]$"),
        (("myopic", "gamma", 1.1), r"label.teachers.myopic.gamma = 1.1: must be in \(0, 1\]$"),
        (("stochastic", "beta", 0.0), r"label.teachers.stochastic.beta = 0.0: must be > 0"),
        (("stochastic", "beta", -1.0), r"label.teachers.stochastic.beta = -1.0: must be > 0"),
        (("mistake", "mistake", 1.0), r"label.teachers.mistake.mistake = 1.0: must be in \[0, 1\)"),
        (("mistake", "mistake", -0.1), r"label.teachers.mistake.mistake = -0.1: must be in \[0, 1"),
        (("skip", "skip", -0.1), r"label.teachers.skip.skip = -0.1: must be >= 0$"),
        (("equal", "equal", -1.0), r"label.teachers.equal.equal = -1.0: must be >= 0"),
    ],
)
def test_invalid_teacher_params_are_one_clear_error(smoke_dict: dict, edit, message) -> None:
    d = copy.deepcopy(smoke_dict)
    if edit[0] == "teacher":
        d["label"]["teacher"] = edit[1]
    else:
        d["label"]["teachers"][edit[0]][edit[1]] = edit[2]
    with pytest.raises(ParamsError, match=message) as err:
        params_from_dict(d, "params.yaml")
    assert "\n" not in str(err.value) and str(err.value).startswith("params.yaml: label.")


def test_a_missing_teacher_key_is_named(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    del d["label"]["teachers"]["oracle"]["equal"]
    with pytest.raises(ParamsError, match=r"label.teachers.oracle.equal: missing required key$"):
        params_from_dict(d)


def test_a_teacher_built_directly_checks_its_fields() -> None:
    with pytest.raises(ValueError, match=r"gamma = 0.0: must be in"):
        _teacher(gamma=0.0)
    with pytest.raises(ValueError, match=r"beta = 0.0: must be > 0"):
        _teacher(beta=0.0)


# --- Table II --------------------------------------------------------------------------------


def _inputs(label: list, omegas: tuple[float, ...] = (0.0,)) -> TaskInputs:
    seeds = tuple(range(len(label)))
    return TaskInputs(
        task="lunar",
        seeds=seeds,
        omegas=omegas,
        per_seed={"label": label, "evaluate_baseline": [None] * len(seeds)},
        per_task={},
        per_omega={"evaluate": {h: [None] * len(seeds) for h in omegas}},
    )


def test_table_two_has_a_row_per_teacher_run_and_none_for_older_outputs() -> None:
    shares = {"oracle": {"agreement": 0.9}, "myopic": {"agreement": 0.7}}
    later = {"oracle": {"agreement": 0.8}, "myopic": {"agreement": None}}
    t = table_two(_inputs([{"source": "oracle", "teachers": shares}, {"teachers": later}]), "%", 1)
    assert t is not None and [r["name"].split(":")[0] for r in t["rows"]] == [
        "teacher oracle",
        "teacher myopic",
    ]
    oracle, myopic = (r["cells"][1] for r in t["rows"])
    assert oracle["mean"] == pytest.approx(85.0) and oracle["status"] == "ok"
    assert myopic["mean"] == pytest.approx(70.0) and "did not record" in myopic["interval"]
    assert all(r["cells"][0]["text"] == "—" for r in t["rows"])
    # Older label outputs (no teachers) and no human seeds: no Table II, as before.
    assert table_two(_inputs([{"source": "oracle"}, None]), "%", 1) is None
