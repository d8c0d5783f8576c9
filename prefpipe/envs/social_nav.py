"""Social navigation: a robot reaches two goals in turn among Social Force Model humans.

Our re-implementation of the environment of Marta et al. (ICRA 2023), Sec. V-B, which the authors
built in Unity: pymunk (version 7) for the bodies and their contacts, :mod:`.social_force` for the
humans' motion and the force field the robot may follow, and numpy ray casting for the robot's
sensor (:mod:`.rays`). The room's pymunk space is built in :mod:`.room` and ``render()``
draws with :mod:`.canvas`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from prefpipe.envs import social_force as sfm
from prefpipe.envs.canvas import top_view
from prefpipe.envs.control import robot_command
from prefpipe.envs.observe import observation, observation_space, scene_geometry, step_info
from prefpipe.envs.rays import HIT_GOAL, HIT_HUMAN, HIT_WALL, RAY_FEATURES, RayCaster
from prefpipe.envs.room import WAYPOINT_MARGIN, build_room, sample_scene

__all__ = ["HIT_GOAL", "HIT_HUMAN", "HIT_WALL", "RAY_FEATURES", "SocialNavEnv"]


class SocialNavEnv(gym.Env[np.ndarray, np.ndarray]):
    """Robot navigation to two goals in a walled room with Social Force Model humans.

    ## Description
    A holonomic disc robot in a square room of side ``room_size`` must reach two navigation goals
    in turn while ``n_humans`` pedestrians walk between random waypoints. The humans move by the
    Social Force Model (Helbing & Molnar 1995; see :mod:`prefpipe.envs.social_force`): a desired
    force toward their waypoint, repulsion from each other *and from the robot* (they react to
    it) and from the walls. The same model gives a force field on the robot (the humans' and the
    walls' repulsion), the "SFM force", which the action decides how strongly to apply. Bodies
    and contacts are simulated with pymunk; the space is rebuilt on every ``reset``, so a seed
    fixes the whole episode.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``, as in the paper:

    - ``a[0], a[1]``: intended acceleration ``robot_max_accel * (a_x, a_y)`` in m/s^2;
    - ``a[2]``: how strongly the SFM force acts, ``w = (a[2] + 1) / 2`` in ``[0, 1]``. The robot's
      acceleration is ``robot_max_accel * (a_x, a_y) + w * F_sfm`` where ``F_sfm`` is the SFM
      force on the robot, clipped to norm ``sfm_force_max``. Speed is capped at
      ``robot_max_speed``.

    ## Observation Space
    ``Box(-1, 1, (4 + 2 n_humans + 2 observe_goal + 4 n_rays,), float32)``, concatenating:

    - robot position, ``(x - L/2) / (L/2)`` per axis (room side L);
    - robot velocity divided by ``robot_max_speed``;
    - the humans' velocities divided by the largest human speed, ``[n_humans, 2]`` flattened;
    - only if ``observe_goal`` (off by default): the current goal's offset from the robot divided
      by L (not in the paper's list; see Arguments);
    - the stacked ray array, ``n_rays`` rays evenly spaced in the world frame from the robot's
      centre, each ``(goal, wall, human, distance)``: a one-hot of what the ray hits first within
      ``ray_range`` and the hit distance over ``ray_range`` (no hit: zeros and 1). Rays see the
      current goal (a disc of ``goal_radius``), the walls and the humans (discs).

    ## Rewards
    The baseline reward R_beta is the sum of named terms, each reported in ``info`` as
    ``reward_<name>``:

    - ``goal``: ``+goal_reward`` on the step each goal is reached;
    - ``collision``: ``-collision_penalty`` on a step where the robot touches a human or a wall;
    - ``time``: ``-time_cost`` every step;
    - ``progress``: ``progress_weight * (d_{t-1} - d_t)``, the decrease of the distance to the
      current goal, a dense shaping term so PPO learns within its budget (``0`` turns it off).

    ## Starting State
    The robot starts at rest at a uniformly random point at least ``robot_radius + 0.5`` m from
    the walls. Goal 1 is at least ``min_goal_separation`` from the robot and goal 2 at least that
    from goal 1, both 1 m from the walls. Humans start at rest at random points 1 m from the
    walls, 1.5 m or more from the robot and clear of each other, each with a random waypoint (also
    1 m from the walls; a new one when within ``sfm_params.arrival_radius`` of it) and a desired
    speed drawn from ``N(human_speed_mean, human_speed_std)`` clipped to two standard deviations.

    ## Episode End
    Terminated when both goals are reached (``info["success"] = 1``) or, with
    ``terminate_on_collision`` (default), on the first collision. Truncated by the registered
    ``TimeLimit`` (``max_episode_steps = 300``, i.e. 30 s at ``dt = 0.1``).

    ## Arguments
    ``gymnasium.make("prefpipe/SocialNav-v0", **kwargs)`` accepts every constructor argument:

    - ``room_size`` (10.0 m), ``n_humans`` (5), ``n_rays`` (16), ``ray_range`` (5.0 m),
      ``dt`` (0.1 s);
    - ``robot_radius`` (0.3 m), ``human_radius`` (0.3 m), ``goal_radius`` (0.5 m),
      ``min_goal_separation`` (3.0 m);
    - ``robot_max_speed`` (1.5 m/s), ``robot_max_accel`` (3.0 m/s^2), ``sfm_force_max``
      (3.0 m/s^2, the clip and the normaliser of the SFM force on the robot);
    - ``human_speed_mean`` (1.34 m/s), ``human_speed_std`` (0.26 m/s), ``sfm_params`` (a
      :class:`~prefpipe.envs.social_force.SocialForceParams`);
    - reward weights ``goal_reward`` (10), ``collision_penalty`` (5), ``time_cost`` (0.01),
      ``progress_weight`` (1.0);
    - ``terminate_on_collision`` (True); ``observe_goal`` (False): the default is exactly the
      paper's observation, where the robot finds the goal with its rays (16 rays 22.5 degrees
      apart see a 0.5 m goal anywhere within about 2.5 m, farther only along a ray); ``True``
      adds the current goal's offset, an easier, fully observed variant;
    - ``render_mode`` (``"rgb_array"`` or None), ``render_size`` (256 px), ``render_rays`` (False).

    ``info`` after every step (floats, plus int ``goals_reached``): ``reward_<name>``;
    ``sfm_force_x``, ``sfm_force_y`` (the SFM force on the robot, unclipped, m/s^2);
    ``sfm_applied_x``, ``sfm_applied_y`` (``w * clip(F_sfm)``, what acted); ``sfm_weight`` (``w``);
    ``sfm_intensity`` = ``w * min(|F_sfm|, sfm_force_max) / sfm_force_max`` in ``[0, 1]``, the
    normalized intensity of the SFM force actually applied; ``sfm_alignment``, the cosine between
    the intended acceleration ``(a_x, a_y)`` and ``F_sfm`` (0 when either is ~0): 1 when the
    policy itself steers along the force field; ``collision``, ``collision_human``,
    ``collision_wall`` (0/1 this step); ``goals_reached``; ``success`` (0/1, both reached);
    ``min_human_distance`` (surface-to-surface clearance to the nearest human, m);
    ``goal_distance`` (centre to the current goal, m); ``robot_x``, ``robot_y``, ``robot_vx``,
    ``robot_vy``. :meth:`geometry` gives the scene as numpy arrays for drawing.
    """

    # Gymnasium declares metadata as an instance attribute (we set render_fps from dt per env).
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        room_size: float = 10.0,
        n_humans: int = 5,
        n_rays: int = 16,
        ray_range: float = 5.0,
        dt: float = 0.1,
        robot_radius: float = 0.3,
        human_radius: float = 0.3,
        goal_radius: float = 0.5,
        min_goal_separation: float = 3.0,
        robot_max_speed: float = 1.5,
        robot_max_accel: float = 3.0,
        sfm_force_max: float = 3.0,
        human_speed_mean: float = 1.34,
        human_speed_std: float = 0.26,
        sfm_params: sfm.SocialForceParams | None = None,
        goal_reward: float = 10.0,
        collision_penalty: float = 5.0,
        time_cost: float = 0.01,
        progress_weight: float = 1.0,
        terminate_on_collision: bool = True,
        observe_goal: bool = False,
        render_size: int = 256,
        render_rays: bool = False,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        for name, value in (
            ("room_size", room_size),
            ("ray_range", ray_range),
            ("dt", dt),
            ("robot_radius", robot_radius),
            ("human_radius", human_radius),
            ("goal_radius", goal_radius),
            ("robot_max_speed", robot_max_speed),
            ("robot_max_accel", robot_max_accel),
            ("sfm_force_max", sfm_force_max),
            ("human_speed_mean", human_speed_mean),
        ):
            if not value > 0:
                raise ValueError(f"SocialNavEnv: {name} must be > 0, got {value!r}")
        if n_humans < 0 or n_rays < 1:
            raise ValueError(
                f"SocialNavEnv: need n_humans >= 0 and n_rays >= 1, got {n_humans}, {n_rays}"
            )
        if human_speed_std < 0:
            raise ValueError(f"SocialNavEnv: human_speed_std must be >= 0, got {human_speed_std!r}")
        if min_goal_separation > room_size - 2.0:
            raise ValueError(
                f"SocialNavEnv: min_goal_separation {min_goal_separation!r} does not fit a room of "
                f"{room_size!r} m with 1 m margins"
            )
        self.render_mode = render_mode
        self.room_size = float(room_size)
        self.n_humans = int(n_humans)
        self.n_rays = int(n_rays)
        self.ray_range = float(ray_range)
        self.dt = float(dt)
        self.robot_radius = float(robot_radius)
        self.human_radius = float(human_radius)
        self.goal_radius = float(goal_radius)
        self.min_goal_separation = float(min_goal_separation)
        self.robot_max_speed = float(robot_max_speed)
        self.robot_max_accel = float(robot_max_accel)
        self.sfm_force_max = float(sfm_force_max)
        self.human_speed_mean = float(human_speed_mean)
        self.human_speed_std = float(human_speed_std)
        self.sfm_params = sfm_params or sfm.SocialForceParams()
        self.reward_weights = {
            "goal": float(goal_reward),
            "collision": float(collision_penalty),
            "time": float(time_cost),
            "progress": float(progress_weight),
        }
        self.terminate_on_collision = bool(terminate_on_collision)
        self.observe_goal = bool(observe_goal)
        self.render_size = int(render_size)
        self.render_rays = bool(render_rays)
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.dt))}

        side = self.room_size
        corners = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
        self.walls = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)  # [4, 2, 2]
        self._rays = RayCaster(
            self.walls, self.n_rays, self.goal_radius, self.human_radius, self.n_humans
        )
        self._human_speed_cap = self.sfm_params.max_speed_factor * (
            self.human_speed_mean + 2.0 * self.human_speed_std
        )

        self.observation_space = observation_space(self.n_humans, self.n_rays, self.observe_goal)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

        self._space: pymunk.Space | None = None

    # ----------------------------------------------------------------------------------- reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        scene = sample_scene(
            self.np_random,
            room_size=self.room_size,
            n_humans=self.n_humans,
            robot_radius=self.robot_radius,
            human_radius=self.human_radius,
            min_goal_separation=self.min_goal_separation,
            human_speed_mean=self.human_speed_mean,
            human_speed_std=self.human_speed_std,
        )
        self._robot_pos = scene.robot_position
        self._robot_vel = np.zeros(2)
        self.goals = scene.goals
        self._goal_index = self._goals_reached = 0
        self._human_pos = scene.human_positions
        self._human_vel = np.zeros((self.n_humans, 2))
        self._human_goals = scene.human_goals
        self._human_speed = scene.human_speeds
        self._human_max_speed = self.sfm_params.max_speed_factor * self._human_speed

        room = self._room = build_room(
            self.walls, self._robot_pos, self.robot_radius, self._human_pos, self.human_radius
        )
        self._space, self._robot_body, self._human_bodies = room.space, room.robot, room.humans
        self._prev_goal_dist = float(np.linalg.norm(self._robot_pos - self.goals[0]))
        self._accel_cmd, self._applied = np.zeros(2), np.zeros(2)
        self._forces = self._compute_forces()
        self._sfm_force = self._forces.robot_total
        obs = self._observation()
        info = step_info(
            self,
            dict.fromkeys(self.reward_weights, 0.0),
            collided_human=False,
            collided_wall=False,
            weight=0.0,
            alignment=0.0,
        )
        return obs, info

    # ------------------------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._space is None:
            raise RuntimeError("SocialNavEnv: call reset() before step()")
        a = np.minimum(np.maximum(np.asarray(action, dtype=np.float64).reshape(3), -1.0), 1.0)
        dt = self.dt

        # Forces of the current state: what the humans feel and the SFM force on the robot.
        forces = self._forces
        f_sfm = forces.robot_total
        accel_cmd, applied, weight, alignment = robot_command(
            a, f_sfm, self.robot_max_accel, self.sfm_force_max
        )

        # Velocities from the forces; pymunk moves the bodies and resolves contacts.
        robot_vel = sfm.cap_speed(
            self._robot_vel + (accel_cmd + applied) * dt, self.robot_max_speed
        )
        human_vel = sfm.cap_speed(self._human_vel + forces.human_total * dt, self._human_max_speed)
        collided_human, collided_wall = self._room.step(robot_vel, human_vel, dt)
        self._read_bodies()
        collided = collided_human or collided_wall

        # Goals and the reward terms.
        goal_dist = self._goal_distance()
        terms = {
            "goal": 0.0,
            "collision": -self.reward_weights["collision"] * float(collided),
            "time": -self.reward_weights["time"],
            "progress": self.reward_weights["progress"] * (self._prev_goal_dist - goal_dist),
        }
        terminated = False
        if goal_dist <= self.goal_radius and self._goals_reached < len(self.goals):
            self._goals_reached += 1
            terms["goal"] = self.reward_weights["goal"]
            if self._goals_reached == len(self.goals):
                terminated = True
            else:
                self._goal_index += 1
                goal_dist = self._goal_distance()
        self._prev_goal_dist = goal_dist
        terminated = terminated or (self.terminate_on_collision and collided)

        # Humans at their waypoint pick a new one.
        to_goal = self._human_goals - self._human_pos
        arrived = np.hypot(to_goal[:, 0], to_goal[:, 1]) < self.sfm_params.arrival_radius
        if arrived.any():
            margin = WAYPOINT_MARGIN
            self._human_goals[arrived] = self.np_random.uniform(
                margin, self.room_size - margin, size=(int(arrived.sum()), 2)
            )

        self._accel_cmd, self._applied, self._sfm_force = accel_cmd, applied, f_sfm
        self._forces = self._compute_forces()
        obs = self._observation()
        info = step_info(
            self,
            terms,
            collided_human=collided_human,
            collided_wall=collided_wall,
            weight=weight,
            alignment=alignment,
        )
        return obs, float(sum(terms.values())), terminated, False, info

    def _read_bodies(self) -> None:
        body = self._robot_body
        self._robot_pos = np.array(body.position)
        self._robot_vel = np.array(body.velocity)
        if self.n_humans:
            bodies = self._human_bodies
            self._human_pos = np.array([b.position for b in bodies])
            self._human_vel = np.array([b.velocity for b in bodies])

    def _compute_forces(self) -> sfm.SocialForces:
        return sfm.social_forces(
            self._human_pos,
            self._human_vel,
            self._human_goals,
            self._human_speed,
            self.walls,
            self.sfm_params,
            robot_position=self._robot_pos,
            robot_velocity=self._robot_vel,
            human_radius=self.human_radius,
            robot_radius=self.robot_radius,
        )

    # ------------------------------------------------------------------------- observation/info
    def cast_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Casts the robot's rays.

        Returns:
            ``(distance, hit)``: ``[n_rays]`` distance from the robot's centre to the first thing
            each ray hits (``inf`` if nothing within ``ray_range``), and ``[n_rays]`` int hit class
            (``HIT_GOAL``, ``HIT_WALL``, ``HIT_HUMAN``, or -1 for none).
        """
        goal = self.goals[self._goal_index]
        return self._rays.cast(self._robot_pos, goal, self._human_pos, self.ray_range)

    def _observation(self) -> np.ndarray:
        return observation(self)

    def _goal_distance(self) -> float:
        goal = self.goals[self._goal_index]
        return math.hypot(self._robot_pos[0] - goal[0], self._robot_pos[1] - goal[1])

    # ----------------------------------------------------------------------------------- drawing
    def geometry(self) -> dict[str, np.ndarray]:
        """The current scene as plain numpy arrays (world metres), e.g. for a Rerun recording.

        Keys: ``walls`` ``[W, 2, 2]``; ``robot_position``, ``robot_velocity`` ``[2]``,
        ``robot_radius`` ``[]``; ``human_positions``, ``human_velocities``, ``human_goals``,
        ``human_forces`` (total SFM force on each) ``[N, 2]``, ``human_radii`` ``[N]``; ``goals``
        ``[2, 2]``, ``goal_radius`` ``[]``, ``current_goal``, ``goals_reached`` (int ``[]``);
        ``sfm_force`` (on the robot, unclipped), ``sfm_applied``, ``accel_command`` ``[2]``, all
        of the last step; ``ray_ends`` ``[K, 2]`` (hit point, or end of range) and ``ray_hits``
        ``[K]`` (hit class or -1).
        """
        if self._space is None:
            raise RuntimeError("SocialNavEnv: call reset() before geometry()")
        return scene_geometry(self)

    def render(self) -> np.ndarray | None:
        """An ``[H, W, 3]`` uint8 top view (``render_mode="rgb_array"``); None otherwise.

        Walls dark grey; goals green (current darker, reached ones grey rings); humans blue with
        their velocity; the robot orange with its velocity (black) and the SFM force on it (red).
        """
        if self.render_mode is None:
            gym.logger.warn("SocialNavEnv.render() called without a render_mode; returning None.")
            return None
        if self._space is None:
            raise RuntimeError("SocialNavEnv: call reset() before render()")
        return top_view(self.geometry(), self.render_size, self.room_size, rays=self.render_rays)
