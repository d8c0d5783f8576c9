"""What :class:`~.social_nav.SocialNavEnv` shows of its state: observation, info and geometry.

The observation space, then functions of the env rather than methods, so that the env module
stays short; each reads the env's current state and changes nothing.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from prefpipe.envs.rays import RAY_FEATURES

if TYPE_CHECKING:
    from prefpipe.envs.social_nav import SocialNavEnv


def observation_space(n_humans: int, n_rays: int, observe_goal: bool) -> spaces.Box:
    """The env's observation space: ``[-1, 1]`` everywhere except ``[0, 1]`` for the rays."""
    obs_dim = 4 + 2 * n_humans + (2 if observe_goal else 0) + RAY_FEATURES * n_rays
    low = -np.ones(obs_dim, dtype=np.float32)
    low[obs_dim - RAY_FEATURES * n_rays :] = 0.0  # rays are one-hots and distances
    return spaces.Box(low, np.ones(obs_dim, dtype=np.float32), dtype=np.float32)


def observation(env: SocialNavEnv) -> np.ndarray:
    """The observation vector of the current state (see the env's Observation Space)."""
    half = 0.5 * env.room_size
    dist, hit = env.cast_rays()
    rays = env._rays.features(dist, hit, env.ray_range)
    parts = [
        (env._robot_pos - half) / half,
        env._robot_vel / env.robot_max_speed,
        (env._human_vel / env._human_speed_cap).ravel(),
    ]
    if env.observe_goal:
        parts.append((env.goals[env._goal_index] - env._robot_pos) / env.room_size)
    parts.append(rays.ravel())
    return np.minimum(np.maximum(np.concatenate(parts), -1.0), 1.0).astype(np.float32)


def min_human_distance(env: SocialNavEnv) -> float:
    """Surface-to-surface clearance from the robot to the nearest human (m; inf if none)."""
    if not env.n_humans:
        return math.inf
    delta = env._human_pos - env._robot_pos
    centre = np.hypot(delta[:, 0], delta[:, 1]).min()
    return float(centre - env.robot_radius - env.human_radius)


def step_info(
    env: SocialNavEnv,
    terms: dict[str, float],
    *,
    collided_human: bool,
    collided_wall: bool,
    weight: float,
    alignment: float,
) -> dict[str, Any]:
    """The ``info`` of a step (see the env's Arguments) given its reward ``terms``."""
    f = env._sfm_force
    f_norm = math.hypot(f[0], f[1])
    info: dict[str, Any] = {f"reward_{name}": float(v) for name, v in terms.items()}
    info.update(
        sfm_force_x=float(f[0]),
        sfm_force_y=float(f[1]),
        sfm_applied_x=float(env._applied[0]),
        sfm_applied_y=float(env._applied[1]),
        sfm_weight=float(weight),
        sfm_intensity=float(weight * min(f_norm, env.sfm_force_max) / env.sfm_force_max),
        sfm_alignment=float(alignment),
        collision=float(collided_human or collided_wall),
        collision_human=float(collided_human),
        collision_wall=float(collided_wall),
        goals_reached=int(env._goals_reached),
        success=float(env._goals_reached == len(env.goals)),
        min_human_distance=min_human_distance(env),
        goal_distance=env._goal_distance(),
        robot_x=float(env._robot_pos[0]),
        robot_y=float(env._robot_pos[1]),
        robot_vx=float(env._robot_vel[0]),
        robot_vy=float(env._robot_vel[1]),
    )
    return info


def scene_geometry(env: SocialNavEnv) -> dict[str, np.ndarray]:
    """The dict :meth:`~.social_nav.SocialNavEnv.geometry` returns (see it for the keys)."""
    dist, hit = env.cast_rays()
    reach = np.where(np.isfinite(dist), dist, env.ray_range)
    return {
        "walls": env.walls.copy(),
        "robot_position": env._robot_pos.copy(),
        "robot_velocity": env._robot_vel.copy(),
        "robot_radius": np.asarray(env.robot_radius),
        "human_positions": env._human_pos.copy(),
        "human_velocities": env._human_vel.copy(),
        "human_goals": env._human_goals.copy(),
        "human_forces": env._forces.human_total.copy(),
        "human_radii": np.full(env.n_humans, env.human_radius),
        "goals": env.goals.copy(),
        "goal_radius": np.asarray(env.goal_radius),
        "current_goal": np.asarray(env._goal_index),
        "goals_reached": np.asarray(env._goals_reached),
        "sfm_force": np.asarray(env._sfm_force, dtype=float).copy(),
        "sfm_applied": env._applied.copy(),
        "accel_command": env._accel_cmd.copy(),
        "ray_ends": env._robot_pos + reach[:, None] * env._rays.directions,
        "ray_hits": hit.astype(np.int64),
    }
