"""The Hopper task: features read from real Hopper-v5 steps, R_p, the metric, rendering."""

from __future__ import annotations

import numpy as np
import pytest

from prefpipe.data import Segments
from prefpipe.tasks import get_task
from prefpipe.tasks.hopper import DT, HEIGHT_CAP, STAND_HEIGHT
from prefpipe.teachers import Teacher

HOPPER = get_task("hopper")


def _rollout(steps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, bool]:
    env = HOPPER.make_env()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    data = env.unwrapped.data
    observations, heights, terminated = [], [], False
    for _ in range(steps):
        observations.append(obs)
        heights.append(float(data.qpos[1]))  # the torso's z in MuJoCo's own state
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 3))
        if terminated or truncated:
            break
    env.close()
    return np.asarray(observations), np.asarray(heights), terminated


def test_features_are_the_torso_height_angle_and_forward_speed_of_real_steps() -> None:
    obs, heights, _ = _rollout(40)
    f = HOPPER.features(obs, [{}] * len(obs))
    assert f.shape == (len(obs), 3) and f.dtype == np.float32
    np.testing.assert_allclose(f[:, 0], heights, atol=1e-6)
    assert f[0, 0] == pytest.approx(STAND_HEIGHT, abs=0.01)  # every episode starts standing
    assert HOPPER.metric(f) == pytest.approx(heights.mean(), abs=1e-6)


def test_preference_pays_height_above_standing_capped_and_never_negative() -> None:
    f = np.zeros((5, 3), np.float32)
    f[:, 0] = [0.8, STAND_HEIGHT, STAND_HEIGHT + 0.2, STAND_HEIGHT + HEIGHT_CAP, 3.0]
    np.testing.assert_allclose(
        HOPPER.preference_reward(f), [0, 0, 0.2, HEIGHT_CAP, HEIGHT_CAP], rtol=1e-6
    )


def test_the_oracle_prefers_the_higher_jump_between_equal_env_returns() -> None:
    q, k = 200, 10
    rng = np.random.default_rng(0)
    feats = np.zeros((2, q, k, 3), np.float32)
    feats[..., 0] = STAND_HEIGHT
    high = rng.random(q) < 0.5  # which side jumps
    feats[0, high, 3:6, 0] += 0.3
    feats[1, ~high, 3:6, 0] += 0.3
    a, b = (
        Segments(
            obs_act=np.zeros((q, k, 4), np.float32),
            mask=np.ones((q, k), np.float32),
            env_reward=np.ones((q, k), np.float32),
            features=feats[i],
        )
        for i in (0, 1)
    )
    labels = Teacher.oracle(HOPPER, 1.0, error_rate=0.0, tie_threshold=0.1).label(a, b, rng)
    np.testing.assert_array_equal(labels[:, 0] == 1.0, high)


def test_episode_stats_and_track() -> None:
    f = np.zeros((4, 3), np.float32)
    f[:, 0] = [1.25, 1.4, 1.3, 0.6]
    f[:, 2] = [1.0, 2.0, 2.0, 1.0]  # forward speed, m/s
    stats = HOPPER.episode_stats(f, np.ones(4), terminated=True)
    assert stats["crash"] == 1 and stats["timeout"] == 0 and stats["length"] == 4
    assert stats["distance"] == pytest.approx(6.0 * DT)
    assert stats["max_height"] == pytest.approx(1.4)
    track = HOPPER.draw(f)["torso"]
    np.testing.assert_allclose(track[:, 0], np.cumsum(f[:, 2]) * DT, rtol=1e-6)
    np.testing.assert_allclose(track[:, 1], f[:, 0])


def test_hopper_renders_offscreen() -> None:
    """MuJoCo's headless EGL rendering works (the query clips need it; `make system-deps`
    installs Mesa's EGL)."""
    env = HOPPER.make_env(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame is not None and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # not a blank image
