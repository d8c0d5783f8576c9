"""LunarLander-v3 (continuous): the oracle prefers approaching the pad from the right.

The paper (Sec. V-B) states the preference ("land from the right") and the metric ("the ratio of
time-steps when the ship is approaching landing from the right to all time-steps") but not R_p.
Our definitions, in observation units (``obs[0]`` is x with the pad centre at 0, ``obs[3]`` is the
vertical velocity, ``obs[6:8]`` the leg contacts):

- *approaching from the right* at step t: x_t > 0 and no leg touches the ground;
- metric r_p: the share of airborne steps (no leg touching) that are right of the pad (paper:
  54.6% for the baseline, 81.6% at Omega_H = 1). We divide by airborne steps, not all steps:
  a policy that lands and then idles on its legs for hundreds of steps before the body sleeps
  would otherwise score near 0% whichever side it came from;
- R_p(s_t) = min(-vy_t, 0.3)^+ * [approaching from the right]: descending on the right pays,
  in proportion to the height lost there, but no faster than a gentle 0.3 per step. Why not a
  constant bonus per step on the right: the oracle itself would then prefer hovering on the right
  until the time limit over landing (the hovering failure the preference literature reports on
  this task). Why the cap: without it a steep dive on the right earns about as much in one
  50-step segment as the -100 of the crash it ends in, and the oracle (and the reward learned
  from it) taught crashing; we measured exactly that (crash rate 95-100% at Omega_H >= 0.5 with
  weight 2). With the cap the total R_p of an episode is bounded by the height (about 60 in these
  units), a segment earns at most 15, and hovering earns nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from prefpipe.tasks.base import Bound, Task, TaskThresholds

if TYPE_CHECKING:
    from prefpipe.shapes import Shape

_X, _Y, _VX, _VY, _LEG1, _LEG2 = range(6)
DESCENT_CAP = 0.3
"""Largest descent speed (obs units per step) that R_p credits."""


class LunarTask(Task):
    name = "lunar"
    env_id = "LunarLander-v3"
    env_kwargs: Mapping[str, Any] = {"continuous": True}
    feature_names = ("x", "y", "vx", "vy", "leg_left", "leg_right")
    metric_name = "airborne steps right of the pad"
    metric_unit = "%"
    outcomes: Mapping[str, str] = {"success": "landed", "crash": "crash", "timeout": "time-out"}
    # Effect: half the paper's gain from Omega_H = 0 to 1 (Table I), (81.6 - 54.6) / 2 = 13.5
    # points (tests/test_checks.py recomputes it from prefpipe.checks.PAPER_TABLE_I).
    thresholds = TaskThresholds(
        effect_abs=13.5,
        kept=(
            Bound("success_mean", "min_vs_base", 0.10),
            Bound("crash_mean", "max", 0.10),
            Bound("timeout_mean", "max", 0.10),
            Bound("env_return_mean", "min_ratio", 0.8),
        ),
        competent=(Bound("success_mean", "min", 0.90), Bound("env_return_mean", "min", 200.0)),
        baseline_reward="estimated",
        max_baseline_queries=1400,
        competent_each=(Bound("success_mean", "min", 0.75),),
        collapse=(Bound("crash_mean", "max", 0.20), Bound("timeout_mean", "max", 0.20)),
    )

    def features(self, obs: np.ndarray, infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        return np.asarray(obs[:, [0, 1, 2, 3, 6, 7]], dtype=np.float32)

    @staticmethod
    def approaching_right(features: np.ndarray) -> np.ndarray:
        return (features[..., _X] > 0) & LunarTask.airborne(features)

    def preference_reward(self, features: np.ndarray) -> np.ndarray:
        descent = np.clip(-features[..., _VY], 0.0, DESCENT_CAP)
        return (descent * self.approaching_right(features)).astype(np.float32)

    @staticmethod
    def airborne(features: np.ndarray) -> np.ndarray:
        return (features[..., _LEG1] < 0.5) & (features[..., _LEG2] < 0.5)

    def metric(self, features: np.ndarray) -> float:
        air = self.airborne(features)
        if not air.any():
            return float("nan")
        return float(100.0 * np.mean(features[air, _X] > 0))

    def episode_stats(
        self, features: np.ndarray, env_rewards: np.ndarray, terminated: bool
    ) -> dict[str, float]:
        # LunarLander sets the last reward to exactly +100 (at rest) or -100 (crash / off screen).
        last = float(env_rewards[-1]) if len(env_rewards) else 0.0
        landed = terminated and last == 100.0
        crashed = terminated and last == -100.0
        return {
            "length": float(len(env_rewards)),
            "success": float(landed),
            "crash": float(crashed),
            "timeout": float(not terminated),
        }

    def draw(self, features: np.ndarray) -> dict[str, np.ndarray]:
        return {"lander": features[:, [_X, _Y]]}

    def draw_static(self, env: gym.Env) -> dict[str, Shape]:
        """The terrain (the moon's edge fixtures) and the helipad with its flag poles."""
        from prefpipe.shapes import Strips

        u: Any = env.unwrapped
        edges = [np.array(f.shape.vertices) for f in u.moon.fixtures]
        x1, x2, y = u.helipad_x1, u.helipad_x2, u.helipad_y
        pad = [np.array([[x1, y], [x2, y]])] + [
            np.array([[x, y], [x, y + 50 / 30.0]])
            for x in (x1, x2)  # 50 px poles, SCALE 30
        ]
        return {
            "terrain": Strips(edges, (90, 90, 90)),
            "helipad": Strips(pad, (204, 204, 0)),
        }

    def draw_step(self, env: gym.Env) -> dict[str, Shape]:
        """The lander's body and legs: their Box2D polygon fixtures in world units."""
        from prefpipe.shapes import Strips

        u: Any = env.unwrapped
        outlines = []
        for body in (u.lander, *u.legs):
            for fixture in body.fixtures:
                pts = [tuple(body.transform * v) for v in fixture.shape.vertices]
                outlines.append(np.array([*pts, pts[0]]))
        return {"lander": Strips(outlines, (128, 102, 230))}


TASK = LunarTask()
