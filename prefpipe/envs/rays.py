"""The social navigation robot's ray sensor: vectorized ray casting against walls and discs.

Hand-written numpy on purpose: all rays are cast against every wall segment and every disc (the
current goal and the humans) in a few array operations per step, and each ray reports the class
of the first thing it hits, which a per-ray loop of pymunk segment queries would do far more
slowly and without the goal (not a pymunk body). Used by :class:`~.social_nav.SocialNavEnv`.
"""

from __future__ import annotations

import numpy as np

HIT_GOAL, HIT_WALL, HIT_HUMAN = 0, 1, 2
"""Ray hit classes: the index of the one-hot entry in each ray's observation block."""
RAY_FEATURES = 4
"""Per ray: one-hot (goal, wall, human) and normalized distance."""

_EPS = 1e-9


class RayCaster:
    """``n_rays`` rays evenly spaced in the world frame, cast against fixed walls and discs.

    Args:
        walls: ``[W, 2, 2]`` wall segments (start, end), fixed for the caster's life.
        n_rays: number of rays; ray ``k`` points at angle ``2 pi k / n_rays``.
        goal_radius: radius of the goal disc (m).
        human_radius: radius of each human disc (m).
        n_humans: number of human discs passed to :meth:`cast`.
    """

    def __init__(
        self,
        walls: np.ndarray,
        n_rays: int,
        goal_radius: float,
        human_radius: float,
        n_humans: int,
    ) -> None:
        self.n_rays = n_rays
        self.n_humans = n_humans
        angles = 2.0 * np.pi * np.arange(self.n_rays) / self.n_rays
        self.directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        """``[n_rays, 2]`` unit direction of each ray."""
        # Ray-wall intersections: origin + t u = start + s delta; the cross products u x delta
        # depend only on the fixed ray directions and walls, so they are computed once.
        self._wall_start = walls[:, 0, :]
        self._wall_delta = walls[:, 1, :] - walls[:, 0, :]
        u, d = self.directions, self._wall_delta
        cross = u[:, None, 0] * d[None, :, 1] - u[:, None, 1] * d[None, :, 0]  # [K, W]
        with np.errstate(divide="ignore"):
            self._inv_cross = np.where(np.abs(cross) > _EPS, 1.0 / cross, 0.0)
        self._parallel = np.abs(cross) <= _EPS
        self._circle_radii = np.full(1 + self.n_humans, human_radius)
        self._circle_radii[0] = goal_radius

    def cast(
        self, origin: np.ndarray, goal: np.ndarray, humans: np.ndarray, ray_range: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Casts the rays from ``origin`` (``[2]``) at the ``goal`` (``[2]``) and ``humans``.

        ``ray_range`` is passed on each call, since the env's attribute may change.

        Returns:
            ``(distance, hit)``: ``[n_rays]`` distance from ``origin`` to the first thing each
            ray hits (``inf`` if nothing within ``ray_range``), and ``[n_rays]`` int hit class
            (``HIT_GOAL``, ``HIT_WALL``, ``HIT_HUMAN``, or -1 for none).
        """
        u = self.directions
        # Walls: t = (p x delta) / (u x delta), s = (p x u) / (u x delta), with p = start - origin.
        p = self._wall_start - origin
        d = self._wall_delta
        t = (p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0])[None, :] * self._inv_cross
        s = (p[None, :, 0] * u[:, None, 1] - p[None, :, 1] * u[:, None, 0]) * self._inv_cross
        valid = (t >= 0) & (s >= 0) & (s <= 1) & ~self._parallel
        t_wall = np.where(valid, t, np.inf).min(axis=1)
        # The current goal and the humans: discs, |origin + t u - centre| = radius.
        centres = np.empty((1 + self.n_humans, 2))
        centres[0] = goal
        centres[1:] = humans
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
        none = dist > ray_range
        return np.where(none, np.inf, dist), np.where(none, -1, hit)

    def features(self, dist: np.ndarray, hit: np.ndarray, ray_range: float) -> np.ndarray:
        """The ``[n_rays, RAY_FEATURES]`` observation block of a :meth:`cast` result.

        Each row is a one-hot of the hit class and the hit distance over ``ray_range`` (no hit:
        zeros and 1).
        """
        rays = np.zeros((self.n_rays, RAY_FEATURES))
        seen = hit >= 0
        rays[np.flatnonzero(seen), hit[seen]] = 1.0
        rays[:, 3] = np.where(seen, dist / ray_range, 1.0)
        return rays
