"""The social navigation env's room: the random starting state and the pymunk space.

pymunk (version 7) simulates the walls, the robot and the humans as frictionless, inelastic
bodies; collision callbacks record whether the robot touched a human or a wall. The space is
built anew on every ``reset`` of :class:`~.social_nav.SocialNavEnv`, so a seed fixes the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk

ROBOT, HUMAN, WALL = 1, 2, 3
"""pymunk collision types."""
WAYPOINT_MARGIN = 1.0
"""Humans' positions and waypoints keep 1 m from the walls, clear of the wall force."""


@dataclass(frozen=True)
class Scene:
    """A random starting state (see the env's Starting State); the env steps its arrays."""

    robot_position: np.ndarray
    """``[2]`` the robot's centre (m)."""
    goals: np.ndarray
    """``[2, 2]`` the two navigation goals, in the order the robot must reach them."""
    human_positions: np.ndarray
    """``[N, 2]`` the humans' centres."""
    human_goals: np.ndarray
    """``[N, 2]`` the humans' first waypoints."""
    human_speeds: np.ndarray
    """``[N]`` the humans' desired speeds (m/s)."""


@dataclass(frozen=True)
class Room:
    """A built pymunk space and the handles the env steps it with."""

    space: pymunk.Space
    robot: pymunk.Body
    """The robot's disc body."""
    humans: list[pymunk.Body]
    """The humans' disc bodies, ``n_humans`` of them, in the order of their positions."""
    contacts: dict[str, bool]
    """``{"human": ..., "wall": ...}``: set True by the collision callbacks when the robot
    touches a human or a wall; :meth:`step` clears both before stepping the space."""

    def step(self, robot_vel: np.ndarray, human_vel: np.ndarray, dt: float) -> tuple[bool, bool]:
        """Sets the bodies' velocities and advances the space by ``dt``.

        Returns:
            ``(collided_human, collided_wall)``: whether the robot touched a human, a wall.
        """
        self.robot.velocity = float(robot_vel[0]), float(robot_vel[1])
        for body, v in zip(self.humans, human_vel.tolist(), strict=True):
            body.velocity = v[0], v[1]
        self.contacts["human"] = self.contacts["wall"] = False
        self.space.step(dt)
        return self.contacts["human"], self.contacts["wall"]


def sample_point(
    rng: np.random.Generator,
    room_size: float,
    margin: float,
    clear_of: list[np.ndarray],
    min_dist: float | list[float],
    *,
    n_humans: int,
) -> np.ndarray:
    """A uniform point ``margin`` from the walls and ``min_dist`` from each of ``clear_of``.

    ``n_humans`` only makes the error message (no point found in 10,000 draws) say why.
    """
    dists = np.broadcast_to(np.asarray(min_dist, dtype=float), (len(clear_of),))
    others = np.array(clear_of).reshape(-1, 2)
    for _ in range(10_000):
        p = rng.uniform(margin, room_size - margin, size=2)
        if np.all(np.linalg.norm(others - p, axis=1) >= dists):
            return p
    raise RuntimeError(
        f"SocialNavEnv: could not place a point in a {room_size} m room; "
        f"too many humans ({n_humans}) or too large a min_goal_separation"
    )


def sample_scene(
    rng: np.random.Generator,
    *,
    room_size: float,
    n_humans: int,
    robot_radius: float,
    human_radius: float,
    min_goal_separation: float,
    human_speed_mean: float,
    human_speed_std: float,
) -> Scene:
    """Draws a starting state from ``rng`` (the env's ``np_random``), always in the same order."""

    def sample(
        margin: float, clear_of: list[np.ndarray], min_dist: float | list[float]
    ) -> np.ndarray:
        return sample_point(rng, room_size, margin, clear_of, min_dist, n_humans=n_humans)

    robot = sample(robot_radius + 0.5, [], 0.0)
    goal1 = sample(1.0, [robot], min_goal_separation)
    goal2 = sample(1.0, [goal1], min_goal_separation)
    margin = WAYPOINT_MARGIN
    positions: list[np.ndarray] = []
    for _ in range(n_humans):
        clear_of = [robot, *positions]
        min_dist = [1.5] + [2.0 * human_radius + 0.2] * len(positions)
        positions.append(sample(margin, clear_of, min_dist))
    human_goals = rng.uniform(margin, room_size - margin, size=(n_humans, 2))
    std = human_speed_std
    speeds = np.clip(
        rng.normal(human_speed_mean, std, size=n_humans),
        max(0.1, human_speed_mean - 2 * std),
        human_speed_mean + 2 * std,
    )
    return Scene(
        robot,
        np.stack([goal1, goal2]),
        np.array(positions).reshape(n_humans, 2),
        human_goals,
        speeds,
    )


def build_room(
    walls: np.ndarray,
    robot_position: np.ndarray,
    robot_radius: float,
    human_positions: np.ndarray,
    human_radius: float,
) -> Room:
    """A pymunk space with the ``[W, 2, 2]`` walls, the robot and the ``[N, 2]`` humans at rest."""
    space = pymunk.Space()
    space.collision_slop = 0.002
    for a, b in walls:
        wall = pymunk.Segment(space.static_body, tuple(a), tuple(b), 0.0)
        wall.collision_type = WALL
        wall.friction = 0.0
        space.add(wall)

    def disc(pos: np.ndarray, radius: float, kind: int) -> pymunk.Body:
        body = pymunk.Body(1.0, math.inf)
        body.position = float(pos[0]), float(pos[1])
        shape = pymunk.Circle(body, radius)
        shape.collision_type = kind
        shape.friction = 0.0
        shape.elasticity = 0.0
        space.add(body, shape)
        return body

    robot = disc(robot_position, robot_radius, ROBOT)
    humans = [disc(p, human_radius, HUMAN) for p in human_positions]

    contacts = {"human": False, "wall": False}

    def touched_human(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        contacts["human"] = True

    def touched_wall(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        contacts["wall"] = True

    space.on_collision(ROBOT, HUMAN, pre_solve=touched_human)
    space.on_collision(ROBOT, WALL, pre_solve=touched_wall)
    return Room(space, robot, humans, contacts)
