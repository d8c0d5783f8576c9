"""The social navigation env's top-view drawing, on a tiny numpy rasterizer.

Hand-written numpy on purpose: ``render()`` needs only filled discs and thick lines, so a few
array operations draw a frame without a drawing library (no pygame, PIL or OpenCV dependency)
and give the same pixels on every machine. Used by :meth:`.social_nav.SocialNavEnv.render`.
"""

from __future__ import annotations

import numpy as np


def top_view(geo: dict[str, np.ndarray], size: int, world: float, *, rays: bool) -> np.ndarray:
    """An ``[size, size, 3]`` uint8 top view of a scene.

    Args:
        geo: the scene, as :meth:`.social_nav.SocialNavEnv.geometry` returns it.
        size: image side in pixels.
        world: the room's side in metres (the image spans ``[0, world]`` on both axes).
        rays: also draw the robot's rays (light grey, under everything else).

    Walls dark grey; goals green (current darker, reached ones grey rings); humans blue with
    their velocity; the robot orange with its velocity (black) and the SFM force on it (red).
    """
    canvas = Canvas(size, world)
    goal_radius = float(geo["goal_radius"])
    goals_reached, goal_index = int(geo["goals_reached"]), int(geo["current_goal"])
    if rays:
        for end in geo["ray_ends"]:
            canvas.line(geo["robot_position"], end, (225, 225, 225), 1)
    for k, goal in enumerate(geo["goals"]):
        if k < goals_reached:
            canvas.disc(goal, goal_radius, (200, 200, 200))
            canvas.disc(goal, goal_radius * 0.8, (255, 255, 255))
        else:
            colour = (40, 170, 70) if k == goal_index else (170, 225, 180)
            canvas.disc(goal, goal_radius, colour)
    for pos, vel, radius in zip(
        geo["human_positions"], geo["human_velocities"], geo["human_radii"], strict=True
    ):
        canvas.disc(pos, float(radius), (50, 90, 200))
        canvas.line(pos, pos + 0.5 * vel, (20, 40, 120), 2)
    robot = geo["robot_position"]
    canvas.disc(robot, float(geo["robot_radius"]), (240, 140, 30))
    canvas.line(robot, robot + 0.5 * geo["robot_velocity"], (0, 0, 0), 2)
    canvas.line(robot, robot + 0.3 * geo["sfm_force"], (220, 30, 30), 2)
    for a, b in geo["walls"]:
        canvas.line(a, b, (60, 60, 60), 4)
    return canvas.image


class Canvas:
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
