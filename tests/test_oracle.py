from __future__ import annotations

import numpy as np
import pytest

from prefpipe.data import Segments
from prefpipe.tasks import get_task
from prefpipe.teachers import Teacher

LUNAR = get_task("lunar")


def _segments(rng: np.random.Generator, q: int, k: int, scale: float = 1.0) -> Segments:
    feats = np.zeros((q, k, len(LUNAR.feature_names)), np.float32)
    return Segments(
        obs_act=np.zeros((q, k, 10), np.float32),
        mask=np.ones((q, k), np.float32),
        env_reward=(rng.normal(size=(q, k)) * scale).astype(np.float32),
        features=feats,
    )


def test_error_rate_is_measured_on_many_pairs() -> None:
    rng = np.random.default_rng(0)
    a, b = _segments(rng, 20_000, 5, scale=10), _segments(rng, 20_000, 5, scale=10)
    truth = Teacher.oracle(LUNAR, 0.0, error_rate=0.0).label(a, b, rng)
    noisy = Teacher.oracle(LUNAR, 0.0, error_rate=0.1).label(a, b, rng)
    flipped = np.mean(truth[:, 0] != noisy[:, 0])
    assert flipped == pytest.approx(0.1, abs=0.01)
    assert np.all(noisy.sum(axis=1) == 1)


def test_zero_error_prefers_the_higher_return_and_ties_within_threshold() -> None:
    rng = np.random.default_rng(1)
    a, b = _segments(rng, 2000, 4), _segments(rng, 2000, 4)
    oracle = Teacher.oracle(LUNAR, 0.0, error_rate=0.0, tie_threshold=0.5)
    labels = oracle.label(a, b, rng)
    diff = a.env_reward.sum(1) - b.env_reward.sum(1)
    tie = np.abs(diff) < 0.5
    assert np.all(labels[tie] == 0.5)
    assert np.all(labels[~tie & (diff > 0), 0] == 1)
    assert np.all(labels[~tie & (diff < 0), 1] == 1)
    assert 0 < tie.mean() < 1


def test_ties_are_not_flipped() -> None:
    rng = np.random.default_rng(2)
    a = _segments(rng, 500, 3)
    labels = Teacher.oracle(LUNAR, 0.0, error_rate=0.5, tie_threshold=1e9).label(a, a, rng)
    assert np.all(labels == 0.5)


def test_preference_term_decides_between_equal_env_returns() -> None:
    # Two segments with the same env reward; a descends on the right side of the pad.
    k = 5
    a = _segments(np.random.default_rng(0), 1, k, scale=0.0)
    b = _segments(np.random.default_rng(0), 1, k, scale=0.0)
    a.features[0, :, 0] = 0.3  # x > 0
    a.features[0, :, 3] = -0.2  # vy < 0: descending
    b.features[0, :, 0] = -0.3  # left side
    b.features[0, :, 3] = -0.2
    labels = Teacher.oracle(LUNAR, 1.0).label(a, b, np.random.default_rng(0))
    assert tuple(labels[0]) == (1.0, 0.0)
    assert Teacher.oracle(LUNAR, 1.0).returns(a)[0] == pytest.approx(k * 0.2)


def test_absorbing_steps_count_zero() -> None:
    a = _segments(np.random.default_rng(0), 1, 4, scale=0.0)
    a.features[0, :, 0], a.features[0, :, 3] = 0.3, -0.25
    a.mask[0, 2:] = 0
    assert Teacher.oracle(LUNAR, 1.0).returns(a)[0] == pytest.approx(0.5)


def test_lunar_metric_is_the_share_of_airborne_steps_right_of_the_pad() -> None:
    f = np.zeros((6, len(LUNAR.feature_names)), np.float32)
    f[:, 0] = [0.2, 0.3, -0.1, 0.4, 0.5, -0.2]  # x
    f[3:, 4] = 1.0  # steps 3.. have the left leg down: not airborne
    assert LUNAR.metric(f) == pytest.approx(100 * 2 / 3)
    assert np.isnan(LUNAR.metric(f[3:]))
    stats = LUNAR.episode_stats(f, np.array([0, 0, 0, 0, 0, 100.0]), terminated=True)
    assert stats["success"] == 1 and stats["crash"] == 0 and stats["timeout"] == 0
    stats = LUNAR.episode_stats(f, np.array([0, 0, 0, 0, 0, -100.0]), terminated=True)
    assert stats["crash"] == 1 and stats["success"] == 0


def test_lunar_preference_caps_the_credited_descent_speed() -> None:
    f = np.zeros((3, len(LUNAR.feature_names)), np.float32)
    f[:, 0] = 0.5  # right of the pad, airborne
    f[:, 3] = [-0.1, -2.0, 0.4]  # gentle descent, a dive, climbing
    np.testing.assert_allclose(LUNAR.preference_reward(f), [0.1, 0.3, 0.0])
