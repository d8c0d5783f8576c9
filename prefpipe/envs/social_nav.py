"""Social navigation: a robot reaches two goals in turn among Social Force Model humans.

Our re-implementation of the environment of Marta et al. (ICRA 2023), Sec. V-B, which the authors
built in Unity: pymunk (version 7) for the bodies and their contacts, :mod:`.social_force` for the
humans' motion and the force field the robot may follow, and numpy ray casting for the robot's
sensor.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from prefpipe.envs import social_force as sfm

HIT_GOAL, HIT_WALL, HIT_HUMAN = 0, 1, 2
"""Ray hit classes: the index of the one-hot entry in each ray's observation block."""
RAY_FEATURES = 4
"""Per ray: one-hot (goal, wall, human) and normalized distance."""

_ROBOT, _HUMAN, _WALL = 1, 2, 3  # pymunk collision types
_EPS = 1e-9
_WAYPOINT_MARGIN = 1.0  # humans' waypoints keep 1 m from the walls, clear of the wall force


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
        angles = 2.0 * np.pi * np.arange(self.n_rays) / self.n_rays
        self._ray_dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        # Ray-wall intersections: origin + t u = start + s delta; the cross products u x delta
        # depend only on the fixed ray directions and walls, so they are computed once.
        self._wall_start = self.walls[:, 0, :]
        self._wall_delta = self.walls[:, 1, :] - self.walls[:, 0, :]
        u, d = self._ray_dirs, self._wall_delta
        cross = u[:, None, 0] * d[None, :, 1] - u[:, None, 1] * d[None, :, 0]  # [K, W]
        with np.errstate(divide="ignore"):
            self._inv_cross = np.where(np.abs(cross) > _EPS, 1.0 / cross, 0.0)
        self._parallel = np.abs(cross) <= _EPS
        self._circle_radii = np.full(1 + self.n_humans, self.human_radius)
        self._circle_radii[0] = self.goal_radius
        self._human_speed_cap = self.sfm_params.max_speed_factor * (
            self.human_speed_mean + 2.0 * self.human_speed_std
        )

        obs_dim = (
            4 + 2 * self.n_humans + (2 if self.observe_goal else 0) + RAY_FEATURES * self.n_rays
        )
        low = -np.ones(obs_dim, dtype=np.float32)
        low[obs_dim - RAY_FEATURES * self.n_rays :] = 0.0  # rays are one-hots and distances
        self.observation_space = spaces.Box(
            low, np.ones(obs_dim, dtype=np.float32), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

        self._space: pymunk.Space | None = None
        self._contacts = {"human": False, "wall": False}

    # ----------------------------------------------------------------------------------- reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        side = self.room_size

        self._robot_pos = self._sample_point(rng, self.robot_radius + 0.5, [], 0.0)
        self._robot_vel = np.zeros(2)
        goal1 = self._sample_point(rng, 1.0, [self._robot_pos], self.min_goal_separation)
        goal2 = self._sample_point(rng, 1.0, [goal1], self.min_goal_separation)
        self.goals = np.stack([goal1, goal2])
        self._goal_index = 0
        self._goals_reached = 0

        margin = _WAYPOINT_MARGIN
        positions: list[np.ndarray] = []
        for _ in range(self.n_humans):
            clear_of = [self._robot_pos, *positions]
            min_dist = [1.5] + [2.0 * self.human_radius + 0.2] * len(positions)
            positions.append(self._sample_point(rng, margin, clear_of, min_dist))
        self._human_pos = np.array(positions).reshape(self.n_humans, 2)
        self._human_vel = np.zeros((self.n_humans, 2))
        self._human_goals = rng.uniform(margin, side - margin, size=(self.n_humans, 2))
        std = self.human_speed_std
        self._human_speed = np.clip(
            rng.normal(self.human_speed_mean, std, size=self.n_humans),
            max(0.1, self.human_speed_mean - 2 * std),
            self.human_speed_mean + 2 * std,
        )
        self._human_max_speed = self.sfm_params.max_speed_factor * self._human_speed

        self._build_space()
        self._prev_goal_dist = float(np.linalg.norm(self._robot_pos - self.goals[0]))
        self._accel_cmd = np.zeros(2)
        self._applied = np.zeros(2)
        self._forces = self._compute_forces()
        self._sfm_force = self._forces.robot_total
        obs = self._observation()
        info = self._info(
            dict.fromkeys(self.reward_weights, 0.0),
            collided_human=False,
            collided_wall=False,
            weight=0.0,
            alignment=0.0,
        )
        return obs, info

    def _sample_point(
        self,
        rng: np.random.Generator,
        margin: float,
        clear_of: list[np.ndarray],
        min_dist: float | list[float],
    ) -> np.ndarray:
        """A uniform point ``margin`` from the walls and ``min_dist`` from each of ``clear_of``."""
        dists = np.broadcast_to(np.asarray(min_dist, dtype=float), (len(clear_of),))
        others = np.array(clear_of).reshape(-1, 2)
        for _ in range(10_000):
            p = rng.uniform(margin, self.room_size - margin, size=2)
            if np.all(np.linalg.norm(others - p, axis=1) >= dists):
                return p
        raise RuntimeError(
            f"SocialNavEnv: could not place a point in a {self.room_size} m room; "
            f"too many humans ({self.n_humans}) or too large a min_goal_separation"
        )

    def _build_space(self) -> None:
        space = pymunk.Space()
        space.collision_slop = 0.002
        for a, b in self.walls:
            wall = pymunk.Segment(space.static_body, tuple(a), tuple(b), 0.0)
            wall.collision_type = _WALL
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

        self._robot_body = disc(self._robot_pos, self.robot_radius, _ROBOT)
        self._human_bodies = [disc(p, self.human_radius, _HUMAN) for p in self._human_pos]

        contacts = self._contacts = {"human": False, "wall": False}

        def touched_human(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
            contacts["human"] = True

        def touched_wall(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
            contacts["wall"] = True

        space.on_collision(_ROBOT, _HUMAN, pre_solve=touched_human)
        space.on_collision(_ROBOT, _WALL, pre_solve=touched_wall)
        self._space = space

    # ------------------------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._space is None:
            raise RuntimeError("SocialNavEnv: call reset() before step()")
        a = np.minimum(np.maximum(np.asarray(action, dtype=np.float64).reshape(3), -1.0), 1.0)
        dt = self.dt

        # Forces of the current state: what the humans feel and the SFM force on the robot.
        forces = self._forces
        f_sfm = forces.robot_total
        f_norm = math.hypot(f_sfm[0], f_sfm[1])
        f_clipped = f_sfm * min(1.0, self.sfm_force_max / f_norm) if f_norm > _EPS else f_sfm
        weight = 0.5 * (a[2] + 1.0)
        accel_cmd = self.robot_max_accel * a[:2]
        applied = weight * f_clipped
        cmd_norm = math.hypot(accel_cmd[0], accel_cmd[1])
        alignment = (
            float(accel_cmd @ f_sfm) / (cmd_norm * f_norm)
            if cmd_norm > 1e-6 and f_norm > 1e-6
            else 0.0
        )

        # Velocities from the forces; pymunk moves the bodies and resolves contacts.
        robot_vel = sfm.cap_speed(
            self._robot_vel + (accel_cmd + applied) * dt, self.robot_max_speed
        )
        human_vel = sfm.cap_speed(self._human_vel + forces.human_total * dt, self._human_max_speed)
        self._robot_body.velocity = float(robot_vel[0]), float(robot_vel[1])
        for body, v in zip(self._human_bodies, human_vel.tolist(), strict=True):
            body.velocity = v[0], v[1]
        self._contacts["human"] = self._contacts["wall"] = False
        self._space.step(dt)
        self._read_bodies()
        collided_human, collided_wall = self._contacts["human"], self._contacts["wall"]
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
            margin = _WAYPOINT_MARGIN
            self._human_goals[arrived] = self.np_random.uniform(
                margin, self.room_size - margin, size=(int(arrived.sum()), 2)
            )

        self._accel_cmd = accel_cmd
        self._applied = applied
        self._sfm_force = f_sfm
        self._forces = self._compute_forces()
        obs = self._observation()
        info = self._info(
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
        origin = self._robot_pos
        u = self._ray_dirs
        # Walls: t = (p x delta) / (u x delta), s = (p x u) / (u x delta), with p = start - origin.
        p = self._wall_start - origin
        d = self._wall_delta
        t = (p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0])[None, :] * self._inv_cross
        s = (p[None, :, 0] * u[:, None, 1] - p[None, :, 1] * u[:, None, 0]) * self._inv_cross
        valid = (t >= 0) & (s >= 0) & (s <= 1) & ~self._parallel
        t_wall = np.where(valid, t, np.inf).min(axis=1)
        # The current goal and the humans: discs, |origin + t u - centre| = radius.
        centres = np.empty((1 + self.n_humans, 2))
        centres[0] = self.goals[self._goal_index]
        centres[1:] = self._human_pos
        m = origin - centres
        b = u @ m.T  # [K, C]
        c = (m * m).sum(axis=1) - self._circle_radii**2
        disc = b * b - c
        t_circle = np.where(c <= 0, 0.0, -b - np.sqrt(np.maximum(disc, 0.0)))
        t_circle = np.where((disc >= 0) & (t_circle >= 0), t_circle, np.inf)
        t_human = t_circle[:, 1:].min(axis=1) if self.n_humans else np.full(self.n_rays, np.inf)
        stacked = np.empty((self.n_rays, 3))
        stacked[:, HIT_GOAL] = t_circle[:, 0]
        stacked[:, HIT_WALL] = t_wall
        stacked[:, HIT_HUMAN] = t_human
        hit = np.argmin(stacked, axis=1)
        dist = stacked[np.arange(self.n_rays), hit]
        none = dist > self.ray_range
        return np.where(none, np.inf, dist), np.where(none, -1, hit)

    def _observation(self) -> np.ndarray:
        half = 0.5 * self.room_size
        dist, hit = self.cast_rays()
        rays = np.zeros((self.n_rays, RAY_FEATURES))
        seen = hit >= 0
        rays[np.flatnonzero(seen), hit[seen]] = 1.0
        rays[:, 3] = np.where(seen, dist / self.ray_range, 1.0)
        parts = [
            (self._robot_pos - half) / half,
            self._robot_vel / self.robot_max_speed,
            (self._human_vel / self._human_speed_cap).ravel(),
        ]
        if self.observe_goal:
            parts.append((self.goals[self._goal_index] - self._robot_pos) / self.room_size)
        parts.append(rays.ravel())
        return np.minimum(np.maximum(np.concatenate(parts), -1.0), 1.0).astype(np.float32)

    def _goal_distance(self) -> float:
        goal = self.goals[self._goal_index]
        return math.hypot(self._robot_pos[0] - goal[0], self._robot_pos[1] - goal[1])

    def _min_human_distance(self) -> float:
        if not self.n_humans:
            return math.inf
        delta = self._human_pos - self._robot_pos
        centre = np.hypot(delta[:, 0], delta[:, 1]).min()
        return float(centre - self.robot_radius - self.human_radius)

    def _info(
        self,
        terms: dict[str, float],
        *,
        collided_human: bool,
        collided_wall: bool,
        weight: float,
        alignment: float,
    ) -> dict[str, Any]:
        f = self._sfm_force
        f_norm = math.hypot(f[0], f[1])
        info: dict[str, Any] = {f"reward_{name}": float(v) for name, v in terms.items()}
        info.update(
            sfm_force_x=float(f[0]),
            sfm_force_y=float(f[1]),
            sfm_applied_x=float(self._applied[0]),
            sfm_applied_y=float(self._applied[1]),
            sfm_weight=float(weight),
            sfm_intensity=float(weight * min(f_norm, self.sfm_force_max) / self.sfm_force_max),
            sfm_alignment=float(alignment),
            collision=float(collided_human or collided_wall),
            collision_human=float(collided_human),
            collision_wall=float(collided_wall),
            goals_reached=int(self._goals_reached),
            success=float(self._goals_reached == len(self.goals)),
            min_human_distance=self._min_human_distance(),
            goal_distance=self._goal_distance(),
            robot_x=float(self._robot_pos[0]),
            robot_y=float(self._robot_pos[1]),
            robot_vx=float(self._robot_vel[0]),
            robot_vy=float(self._robot_vel[1]),
        )
        return info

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
        dist, hit = self.cast_rays()
        reach = np.where(np.isfinite(dist), dist, self.ray_range)
        return {
            "walls": self.walls.copy(),
            "robot_position": self._robot_pos.copy(),
            "robot_velocity": self._robot_vel.copy(),
            "robot_radius": np.asarray(self.robot_radius),
            "human_positions": self._human_pos.copy(),
            "human_velocities": self._human_vel.copy(),
            "human_goals": self._human_goals.copy(),
            "human_forces": self._forces.human_total.copy(),
            "human_radii": np.full(self.n_humans, self.human_radius),
            "goals": self.goals.copy(),
            "goal_radius": np.asarray(self.goal_radius),
            "current_goal": np.asarray(self._goal_index),
            "goals_reached": np.asarray(self._goals_reached),
            "sfm_force": np.asarray(self._sfm_force, dtype=float).copy(),
            "sfm_applied": self._applied.copy(),
            "accel_command": self._accel_cmd.copy(),
            "ray_ends": self._robot_pos + reach[:, None] * self._ray_dirs,
            "ray_hits": hit.astype(np.int64),
        }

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
        canvas = _Canvas(self.render_size, self.room_size)
        geo = self.geometry()
        if self.render_rays:
            for end in geo["ray_ends"]:
                canvas.line(geo["robot_position"], end, (225, 225, 225), 1)
        for k, goal in enumerate(geo["goals"]):
            if k < self._goals_reached:
                canvas.disc(goal, self.goal_radius, (200, 200, 200))
                canvas.disc(goal, self.goal_radius * 0.8, (255, 255, 255))
            else:
                colour = (40, 170, 70) if k == self._goal_index else (170, 225, 180)
                canvas.disc(goal, self.goal_radius, colour)
        for pos, vel in zip(geo["human_positions"], geo["human_velocities"], strict=True):
            canvas.disc(pos, self.human_radius, (50, 90, 200))
            canvas.line(pos, pos + 0.5 * vel, (20, 40, 120), 2)
        robot = geo["robot_position"]
        canvas.disc(robot, self.robot_radius, (240, 140, 30))
        canvas.line(robot, robot + 0.5 * geo["robot_velocity"], (0, 0, 0), 2)
        canvas.line(robot, robot + 0.3 * geo["sfm_force"], (220, 30, 30), 2)
        for a, b in geo["walls"]:
            canvas.line(a, b, (60, 60, 60), 4)
        return canvas.image


class _Canvas:
    """A tiny numpy rasterizer for discs and thick lines in world coordinates (y up)."""

    def __init__(self, size: int, world: float) -> None:
        self.image = np.full((size, size, 3), 255, dtype=np.uint8)
        self.size = size
        self.scale = size / world

    def _px(self, p: np.ndarray) -> tuple[float, float]:
        return float(p[0]) * self.scale, self.size - float(p[1]) * self.scale

    def disc(self, centre: np.ndarray, radius: float, colour: tuple[int, int, int]) -> None:
        cx, cy = self._px(centre)
        r = radius * self.scale
        x0, x1 = max(0, int(cx - r)), min(self.size, int(cx + r) + 2)
        y0, y1 = max(0, int(cy - r)), min(self.size, int(cy + r) + 2)
        if x0 >= x1 or y0 >= y1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1]
        mask = (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= r * r
        self.image[y0:y1, x0:x1][mask] = colour

    def line(self, a: np.ndarray, b: np.ndarray, colour: tuple[int, int, int], width: int) -> None:
        ax, ay = self._px(a)
        bx, by = self._px(b)
        n = int(max(abs(bx - ax), abs(by - ay))) + 2
        xs = np.linspace(ax, bx, n)
        ys = np.linspace(ay, by, n)
        half = width // 2
        for dx in range(-half, width - half):
            for dy in range(-half, width - half):
                px = np.clip((xs + dx).astype(int), 0, self.size - 1)
                py = np.clip((ys + dy).astype(int), 0, self.size - 1)
                self.image[py, px] = colour
