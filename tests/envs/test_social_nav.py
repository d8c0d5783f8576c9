"""The social navigation environment: API, determinism, rays, rewards, goals and collisions."""

from __future__ import annotations

import importlib
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import prefpipe.envs
from prefpipe.envs import SOCIAL_NAV_ID, SOCIAL_NAV_MAX_EPISODE_STEPS
from prefpipe.envs.social_nav import HIT_GOAL, HIT_HUMAN, HIT_WALL, SocialNavEnv

INFO_KEYS = {
    "reward_goal",
    "reward_collision",
    "reward_time",
    "reward_progress",
    "sfm_force_x",
    "sfm_force_y",
    "sfm_applied_x",
    "sfm_applied_y",
    "sfm_weight",
    "sfm_intensity",
    "sfm_alignment",
    "collision",
    "collision_human",
    "collision_wall",
    "goals_reached",
    "success",
    "min_human_distance",
    "goal_distance",
    "robot_x",
    "robot_y",
    "robot_vx",
    "robot_vy",
}


def greedy(env: SocialNavEnv, a3: float = 1.0) -> np.ndarray:
    """Accelerates toward the current goal at full speed (a scripted baseline)."""
    to_goal = env.goals[env._goal_index] - env._robot_pos
    v_des = env.robot_max_speed * to_goal / max(np.linalg.norm(to_goal), 1e-6)
    acc = (v_des - env._robot_vel) / 0.5 / env.robot_max_accel
    return np.array([*np.clip(acc, -1, 1), a3], dtype=np.float32)


def place(
    env: SocialNavEnv,
    robot: tuple[float, float],
    humans: list[tuple[float, float]],
    goal: tuple[float, float],
) -> None:
    """Puts the robot, the humans and the current goal where a test needs them."""
    env._robot_pos = np.array(robot, dtype=float)
    env._human_pos = np.array(humans, dtype=float).reshape(-1, 2)
    env.goals[env._goal_index] = goal


def test_check_env_passes_without_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(SOCIAL_NAV_ID, render_mode="rgb_array").unwrapped)
        check_env(gym.make(SOCIAL_NAV_ID, n_humans=0, observe_goal=True).unwrapped)


def test_registration_is_idempotent_with_time_limit() -> None:
    importlib.reload(prefpipe.envs)
    prefpipe.envs.register_envs()
    env = gym.make(SOCIAL_NAV_ID, n_humans=2)
    assert env.spec is not None and env.spec.max_episode_steps == SOCIAL_NAV_MAX_EPISODE_STEPS
    assert isinstance(env.unwrapped, SocialNavEnv) and env.unwrapped.n_humans == 2
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated
        steps += 1
    assert steps == SOCIAL_NAV_MAX_EPISODE_STEPS


def rollout(
    env: SocialNavEnv, seed: int, steps: int
) -> tuple[list[np.ndarray], list[float], list[dict]]:
    obs, info = env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, 3)).astype(np.float32)
    observations, rewards, infos = [obs], [], [info]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            obs, info = env.reset()
            observations.append(obs)
    return observations, rewards, infos


def test_same_seed_same_trajectory() -> None:
    env = SocialNavEnv()
    first = rollout(env, seed=3, steps=400)
    second = rollout(env, seed=3, steps=400)  # same instance: the space is rebuilt on reset
    third = rollout(SocialNavEnv(), seed=3, steps=400)
    for other in (second, third):
        for a, b in zip(first[0], other[0], strict=True):
            np.testing.assert_array_equal(a, b)
        assert first[1] == other[1]
        assert first[2] == other[2]
    different = rollout(env, seed=4, steps=5)
    assert not np.array_equal(first[0][0], different[0][0])


def test_observations_inside_space_and_reward_terms_sum() -> None:
    env = SocialNavEnv(n_humans=8)
    observations, rewards, infos = rollout(env, seed=1, steps=1500)
    assert all(env.observation_space.contains(o) for o in observations)
    obs_dim = 4 + 2 * 8 + 4 * 16  # no goal offset by default: the paper's observation
    assert env.observation_space.shape == (obs_dim,)
    for reward, info in zip(rewards, infos[1:], strict=True):
        assert INFO_KEYS <= info.keys()
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 4
        assert reward == pytest.approx(sum(terms), abs=1e-12)
        assert 0.0 <= info["sfm_intensity"] <= 1.0 and -1.0 <= info["sfm_alignment"] <= 1.0
        assert info["sfm_intensity"] == pytest.approx(
            np.hypot(info["sfm_applied_x"], info["sfm_applied_y"]) / env.sfm_force_max
        )
    # A random policy bumps into walls: collisions are seen, penalized and end episodes.
    assert any(i["collision"] == 1.0 and i["reward_collision"] == -5.0 for i in infos[1:])


def test_rays_see_walls_humans_and_goals_at_the_right_distances() -> None:
    env = SocialNavEnv(n_humans=1, n_rays=4, ray_range=5.0)  # rays along +x, +y, -x, -y
    env.reset(seed=0)
    place(env, robot=(2.0, 5.0), humans=[(4.0, 5.0)], goal=(2.0, 7.0))
    dist, hit = env.cast_rays()
    np.testing.assert_allclose(dist, [2.0 - 0.3, 2.0 - 0.5, 2.0, 5.0])
    np.testing.assert_array_equal(hit, [HIT_HUMAN, HIT_GOAL, HIT_WALL, HIT_WALL])
    rays = env._observation()[-16:].reshape(4, 4)
    np.testing.assert_allclose(rays[:, 3], dist / 5.0, rtol=1e-6)
    np.testing.assert_array_equal(rays[:, :3], np.eye(3)[hit])
    # A human in front of the goal hides it; beyond ray_range nothing is seen.
    place(env, robot=(2.0, 5.0), humans=[(2.0, 6.0)], goal=(2.0, 8.0))
    env.ray_range = 1.0
    dist, hit = env.cast_rays()
    np.testing.assert_array_equal(hit, [-1, HIT_HUMAN, -1, -1])
    np.testing.assert_allclose(dist[1], 0.7)
    rays = env._observation()[-16:].reshape(4, 4)
    np.testing.assert_array_equal(rays[0], [0, 0, 0, 1])


def test_greedy_robot_reaches_both_goals_and_terminates() -> None:
    env = SocialNavEnv(n_humans=0)
    env.reset(seed=5)
    infos, total = [], 0.0
    for _ in range(300):
        _, reward, terminated, _, info = env.step(greedy(env))
        infos.append(info)
        total += reward
        if terminated:
            break
    assert terminated and info["success"] == 1.0 and info["goals_reached"] == 2
    assert sum(i["reward_goal"] for i in infos) == 20.0
    assert [i["goals_reached"] for i in infos].count(1) >= 1  # goal 1 first, then goal 2
    assert all(i["collision"] == 0.0 for i in infos)
    assert total > 20.0  # goals + progress outweigh the time cost


def test_collision_penalty_and_termination_option() -> None:
    for terminate in (True, False):
        env = SocialNavEnv(n_humans=0, terminate_on_collision=terminate)
        env.reset(seed=0)
        for _ in range(200):
            _, _, terminated, _, info = env.step(np.array([-1.0, 0.0, -1.0], np.float32))
            if info["collision"]:
                break
        assert info["collision_wall"] == 1.0 and info["reward_collision"] == -5.0
        assert terminated is terminate
        assert info["robot_x"] < 0.3 + 0.05  # it is against the wall at x = 0


def test_sfm_weight_scales_the_applied_force() -> None:
    env = SocialNavEnv(n_humans=0)
    env.reset(seed=0)
    place(env, robot=(0.5, 5.0), humans=[], goal=(8.0, 8.0))
    env._robot_body.position = (0.5, 5.0)
    env._forces = env._compute_forces()
    _, _, _, _, off = env.step(np.array([0.0, 0.0, -1.0], np.float32))
    assert off["sfm_force_x"] > 0  # the left wall pushes the robot to +x
    assert off["sfm_applied_x"] == 0.0 and off["sfm_intensity"] == 0.0
    assert off["robot_vx"] == 0.0
    _, _, _, _, on = env.step(np.array([1.0, 0.0, 1.0], np.float32))
    assert on["sfm_weight"] == 1.0 and on["sfm_intensity"] == pytest.approx(1.0)  # clipped
    assert on["sfm_applied_x"] == pytest.approx(env.sfm_force_max)
    assert on["sfm_alignment"] == pytest.approx(1.0)  # steering along the force field
    assert on["robot_vx"] == pytest.approx((env.robot_max_accel + env.sfm_force_max) * env.dt)


def test_humans_walk_and_avoid_the_robot() -> None:
    env = SocialNavEnv(n_humans=5)
    env.reset(seed=2)
    start = env._human_pos.copy()
    closest = np.inf
    for _ in range(200):
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        closest = min(closest, info["min_human_distance"])
        if terminated:
            break
    assert np.linalg.norm(env._human_pos - start, axis=1).min() > 0.5
    assert np.all((env._human_pos > 0) & (env._human_pos < env.room_size))
    assert closest < 3.0  # someone came by


def test_render_and_geometry() -> None:
    env = SocialNavEnv(render_mode="rgb_array", n_humans=3, render_size=128, render_rays=True)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame is not None and frame.shape == (128, 128, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) >= 5  # walls, goals, humans, robot
    geo = env.geometry()
    assert geo["walls"].shape == (4, 2, 2) and geo["goals"].shape == (2, 2)
    assert geo["human_positions"].shape == (3, 2) and geo["human_radii"].shape == (3,)
    assert geo["ray_ends"].shape == (16, 2) and geo["ray_hits"].shape == (16,)
    assert all(isinstance(v, np.ndarray) for v in geo.values())
    with pytest.warns(UserWarning, match="render_mode"):
        assert SocialNavEnv().render() is None


def test_bad_arguments_are_rejected() -> None:
    with pytest.raises(ValueError, match="room_size"):
        SocialNavEnv(room_size=0.0)
    with pytest.raises(ValueError, match="min_goal_separation"):
        SocialNavEnv(room_size=4.0, min_goal_separation=3.0)
    with pytest.raises(ValueError, match="render_mode"):
        SocialNavEnv(render_mode="human")


def test_observation_layout() -> None:
    env = SocialNavEnv(n_humans=2, n_rays=8, observe_goal=True)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.array([1.0, 0.5, 0.0], np.float32))
    assert obs.shape == (4 + 4 + 2 + 32,)
    np.testing.assert_allclose(obs[:2], (env._robot_pos - 5.0) / 5.0, rtol=1e-6)
    np.testing.assert_allclose(obs[2:4], env._robot_vel / env.robot_max_speed, rtol=1e-6)
    np.testing.assert_allclose(obs[4:8], (env._human_vel / env._human_speed_cap).ravel(), rtol=1e-5)
    np.testing.assert_allclose(obs[8:10], (env.goals[0] - env._robot_pos) / 10.0, rtol=1e-6)
    rays = obs[10:].reshape(8, 4)
    assert np.all(rays[:, :3].sum(axis=1) <= 1) and np.all((rays >= 0) & (rays <= 1))


def test_driving_into_a_human_is_a_human_collision() -> None:
    env = SocialNavEnv(n_humans=1)
    env.reset(seed=0)
    human = (env.room_size - 0.32, 5.0)  # pinned against the right wall: it cannot get away
    env._human_pos[0] = human
    env._human_bodies[0].position = human
    env._human_goals[0] = human
    env._robot_pos = np.array([env.room_size - 2.0, 5.0])
    env._robot_body.position = tuple(env._robot_pos)
    env.goals[0] = (1.5, 1.5)
    env._forces = env._compute_forces()
    for _ in range(30):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0, -1.0], np.float32))
        if terminated:
            break
    assert info["collision_human"] == 1.0 and info["collision_wall"] == 0.0 and terminated
    assert info["min_human_distance"] < 0.01


@pytest.mark.parametrize(
    "code",
    [
        "import gymnasium, prefpipe; gymnasium.make('prefpipe/SocialNav-v0')",
        "import gymnasium; gymnasium.make('prefpipe:prefpipe/SocialNav-v0')",
    ],
)
def test_the_env_is_made_by_id_after_import_prefpipe_alone(code: str) -> None:
    """A fresh interpreter: nothing but ``import prefpipe`` (or Gymnasium's module:id form)."""
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]


def test_robot_command_clips_the_sfm_force_and_measures_alignment() -> None:
    from prefpipe.envs.control import robot_command

    accel, applied, weight, alignment = robot_command(
        np.array([0.0, 1.0, 0.0]), np.array([6.0, 8.0]), robot_max_accel=3.0, sfm_force_max=2.0
    )
    np.testing.assert_allclose(accel, [0.0, 3.0])
    assert weight == 0.5
    np.testing.assert_allclose(applied, 0.5 * 2.0 * np.array([0.6, 0.8]))  # clipped to norm 2
    assert alignment == pytest.approx(0.8)
    _, applied, _, alignment = robot_command(np.zeros(3), np.zeros(2), 3.0, 2.0)
    assert np.all(applied == 0.0) and alignment == 0.0  # no force, no intent: no NaN
