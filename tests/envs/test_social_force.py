"""The Social Force Model on cases with closed-form answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from prefpipe.envs import social_force as sfm

P = sfm.SocialForceParams()
WALL = np.array([[[0.0, 0.0], [10.0, 0.0]]])  # the x axis from 0 to 10


def test_standing_pair_matches_closed_form() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    f = sfm.pedestrian_repulsion(pos, np.zeros((2, 2)), np.zeros((2, 2)), P)
    expected = P.ped_strength / P.ped_range * math.exp(-1.0 / P.ped_range)
    np.testing.assert_allclose(f[0, 1], [-expected, 0.0], rtol=1e-9)
    np.testing.assert_allclose(f[1, 0], [expected, 0.0], rtol=1e-9)
    np.testing.assert_array_equal(f[0, 0], 0.0)


def test_head_on_pair_repels_symmetrically() -> None:
    pos = np.array([[-1.0, 0.0], [1.0, 0.0]])
    vel = np.array([[1.2, 0.0], [-1.2, 0.0]])
    headings = sfm.headings_from(vel)
    f = sfm.pedestrian_repulsion(pos, vel, headings, P)
    np.testing.assert_allclose(f[0, 1], -f[1, 0], atol=1e-12)
    assert f[0, 1, 0] < 0 and abs(f[0, 1, 1]) < 1e-12  # pushed back along the line
    # The ellipse reaches along the other's step: approaching repels more than standing still.
    standing = sfm.pedestrian_repulsion(pos, np.zeros((2, 2)), headings, P)
    assert abs(f[0, 1, 0]) > 2 * abs(standing[0, 1, 0])


def test_field_of_view_weakens_forces_from_behind() -> None:
    pos = np.array([[0.0, 0.0], [-1.0, 0.0]])  # agent 1 is behind agent 0
    still = np.zeros((2, 2))
    ahead = sfm.pedestrian_repulsion(pos, still, np.array([[-1.0, 0.0], [0.0, 0.0]]), P)
    behind = sfm.pedestrian_repulsion(pos, still, np.array([[1.0, 0.0], [0.0, 0.0]]), P)
    np.testing.assert_allclose(behind[0, 1], P.fov_weight * ahead[0, 1])


def test_radii_measure_the_potential_from_contact() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    still = np.zeros((2, 2))
    point = sfm.pedestrian_repulsion(pos, still, still, P)
    bodies = sfm.pedestrian_repulsion(pos, still, still, P, radii=np.array([0.3, 0.2]))
    np.testing.assert_allclose(bodies, point * math.exp(0.5 / P.ped_range))


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (5, 2), elements=st.floats(-5, 5)))
def test_standing_pedestrians_obey_newtons_third_law(pos: np.ndarray) -> None:
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(5)
    if dist.min() < 1e-3:
        return
    f = sfm.pedestrian_repulsion(pos, np.zeros((5, 2)), np.zeros((5, 2)), P)
    np.testing.assert_allclose(f, -f.transpose(1, 0, 2), atol=1e-9)
    # Repulsive: each pairwise force points from the other agent to this one.
    r = pos[:, None] - pos[None]
    assert np.all(np.einsum("abi,abi->ab", f, r) >= -1e-12)


def test_wall_force_points_away_and_decays() -> None:
    pos = np.array([[5.0, 0.5], [5.0, 1.0], [5.0, 2.0], [12.0, 1.0]])
    f = sfm.wall_repulsion(pos, WALL, P)
    expected = P.wall_strength / P.wall_range * np.exp(-np.array([0.5, 1.0, 2.0]) / P.wall_range)
    np.testing.assert_allclose(f[:3, 1], expected)
    np.testing.assert_allclose(f[:3, 0], 0.0, atol=1e-12)
    assert f[0, 1] > f[1, 1] > f[2, 1] > 0
    # Past the end of the segment the force comes from the endpoint (10, 0).
    d = np.hypot(2.0, 1.0)
    np.testing.assert_allclose(
        f[3],
        P.wall_strength / P.wall_range * math.exp(-d / P.wall_range) * np.array([2.0, 1.0]) / d,
    )
    below = sfm.wall_repulsion(np.array([[5.0, -0.5]]), WALL, P)
    assert below[0, 1] < 0  # on the other side it pushes the other way


def test_desired_force_relaxes_to_desired_velocity() -> None:
    f = sfm.desired_force(
        np.zeros((1, 2)), np.array([[0.0, 1.0]]), np.array([[10.0, 0.0]]), np.array([1.3]), P
    )
    np.testing.assert_allclose(f[0], np.array([1.3, -1.0]) / P.tau)


def test_human_walks_to_its_goal_and_stops() -> None:
    pos, vel = np.array([[1.0, 1.0]]), np.zeros((1, 2))
    goal, speed = np.array([[6.0, 4.0]]), np.array([1.34])
    top = 0.0
    for _ in range(300):  # 30 s
        forces = sfm.social_forces(pos, vel, goal, speed, np.zeros((0, 2, 2)), P)
        pos, vel = sfm.integrate(pos, vel, forces.human_total, P.max_speed_factor * speed, 0.1)
        top = max(top, float(np.linalg.norm(vel)))
    assert np.linalg.norm(pos - goal) < 0.05
    assert np.linalg.norm(vel) < 0.02
    assert 1.2 < top <= P.max_speed_factor * 1.34 + 1e-9


def test_humans_react_to_the_robot_and_the_robot_feels_them() -> None:
    humans = np.array([[0.0, 0.0]])
    goal, speed, no_walls = np.array([[0.0, 5.0]]), np.array([1.0]), np.zeros((0, 2, 2))
    alone = sfm.social_forces(humans, np.zeros((1, 2)), goal, speed, no_walls, P)
    with_robot = sfm.social_forces(
        humans,
        np.zeros((1, 2)),
        goal,
        speed,
        no_walls,
        P,
        robot_position=np.array([0.0, 0.8]),
        robot_velocity=np.zeros(2),
    )
    np.testing.assert_array_equal(alone.robot_total, 0.0)
    assert with_robot.human_total[0, 1] < alone.human_total[0, 1]  # pushed back from the robot
    assert with_robot.robot_total[1] > 0  # the robot is pushed away from the human
    np.testing.assert_allclose(with_robot.human_desired, alone.human_desired)


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="tau"):
        sfm.SocialForceParams(tau=0.0)
    with pytest.raises(ValueError, match="fov_weight"):
        sfm.SocialForceParams(fov_weight=1.5)
