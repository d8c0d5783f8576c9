"""Social navigation (paper Sec. V-B, our pymunk + Social Force Model env): the oracle prefers
trajectories that follow the SFM force.

The paper's heuristic "prefers trajectories which follow SFM, when possible" and its metric is
"the normalized intensity of the force field due to SFM" (Table I: 0.37 baseline, 0.51 at
Omega_H = 1). Our definitions, from the env's ``info`` (see
:class:`prefpipe.envs.social_nav.SocialNavEnv`):

- metric: the mean over all steps of ``sfm_intensity`` = w * min(|F_sfm|, F_max) / F_max, the
  normalized intensity of the SFM force the robot lets act on itself (w from the action's third
  component);
- R_p per step = ``sfm_intensity``, in [0, 1]. The task's ``preference_weight`` in params scales
  it against R_beta (goals +10 each, collisions -5 and the end of the episode, time -0.01 and
  progress toward the goal per step). At 1.0 a 2.5 s segment's R_p (about 4.5 at the intensity
  of 0.18 a goal-seeking robot sees) is comparable to its progress term (about 2-4); with 0.25
  we measured no change of the metric with Omega_H, and at 1.0 R_p decided 17% of the strict
  labels, so params.yaml uses 3.0 (a third; research/experiments/social-nav-2026-12-16.md). It also
  means a whole 300-step episode spent at full intensity inside the humans' force field would
  outweigh the two goals (20): an oracle this strong can prefer lingering near people, which is
  why the report shows success rate and time to goal next to the metric.

Also reported per episode (CrowdNav / SocNavGym's standard metrics): success (both goals),
collision, time to goal (steps of successful episodes) and the minimum distance to a human.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from prefpipe.tasks.base import Bound, Task, TaskThresholds

if TYPE_CHECKING:
    from prefpipe.shapes import Shape

FEATURES = (
    "sfm_intensity",
    "sfm_alignment",
    "collision",
    "goals_reached",
    "success",
    "min_human_distance",
    "goal_distance",
    "robot_x",
    "robot_y",
)
_INTENSITY, _ALIGN, _COLLISION, _GOALS, _SUCCESS, _MIN_DIST, _GOAL_DIST, _X, _Y = range(9)
_RAY_COLORS = {-1: (225, 225, 225), 0: (40, 170, 70), 1: (120, 120, 120), 2: (50, 90, 200)}
"""Ray colour by hit class (none, goal, wall, human; see prefpipe.envs.social_nav)."""


class SocialNavTask(Task):
    name = "social_nav"
    env_id = "prefpipe/SocialNav-v0"
    env_kwargs: Mapping[str, Any] = {}
    feature_names = FEATURES
    metric_name = "normalized SFM force intensity"
    metric_unit = ""
    outcomes: Mapping[str, str] = {"success": "success", "collision": "collisions"}
    # Effect: half the paper's relative gain from Omega_H = 0 to 1 (Table I), (0.51 / 0.37 - 1)
    # / 2 = 18.9% (tests/test_checks.py recomputes it from prefpipe.checks.PAPER_TABLE_I).
    thresholds = TaskThresholds(
        effect_rel=0.189,
        kept=(
            Bound("success_mean", "min_vs_base", 0.10),
            Bound("collision_mean", "max_vs_base", 0.05),
            Bound("env_return_mean", "min_ratio", 0.75),
        ),
        competent=(Bound("success_mean", "min", 0.80),),
        collapse=(Bound("collision_mean", "max_vs_base", 0.10),),
    )

    def register(self) -> None:
        import prefpipe.envs  # noqa: F401  (registers prefpipe/SocialNav-v0)

    def features(self, obs: np.ndarray, infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        return np.array(
            [[float(info.get(k, 0.0)) for k in FEATURES] for info in infos], dtype=np.float32
        )

    def preference_reward(self, features: np.ndarray) -> np.ndarray:
        return np.asarray(features[..., _INTENSITY], dtype=np.float32)

    def metric(self, features: np.ndarray) -> float:
        if len(features) == 0:
            return float("nan")
        return float(np.mean(features[:, _INTENSITY]))

    def episode_stats(
        self, features: np.ndarray, env_rewards: np.ndarray, terminated: bool
    ) -> dict[str, float]:
        success = float(features[-1, _SUCCESS] > 0.5)
        return {
            "length": float(len(env_rewards)),
            "success": success,
            "collision": float(features[:, _COLLISION].max() > 0.5),
            "timeout": float(not terminated),
            "time_to_goal": float(len(env_rewards)) if success else float("nan"),
            "min_human_distance": float(features[:, _MIN_DIST].min()),
        }

    def draw(self, features: np.ndarray) -> dict[str, np.ndarray]:
        return {"robot": features[:, [_X, _Y]]}

    def draw_static(self, env: gym.Env) -> dict[str, Shape]:
        """The room's walls."""
        from prefpipe.shapes import Strips

        u: Any = env.unwrapped
        return {"walls": Strips(list(u.geometry()["walls"]), (60, 60, 60))}

    def draw_step(self, env: gym.Env) -> dict[str, Shape]:
        """Robot, humans, goals (current dark green, reached grey), rays coloured by what they
        hit, and arrows: the SFM force on the robot (red), the robot's and humans' velocities."""
        from prefpipe.shapes import Arrows, Circles, Strips

        g = env.unwrapped.geometry()  # type: ignore[attr-defined]
        robot = g["robot_position"]
        n_goals = len(g["goals"])
        goal_colors = np.array(
            [
                (200, 200, 200) if k < int(g["goals_reached"])
                else (40, 170, 70) if k == int(g["current_goal"])
                else (170, 225, 180)
                for k in range(n_goals)
            ],
            dtype=np.uint8,
        )  # fmt: skip
        ray_colors = np.array([_RAY_COLORS.get(int(h), _RAY_COLORS[-1]) for h in g["ray_hits"]])
        humans = g["human_positions"]
        return {
            "goals": Circles(g["goals"], float(g["goal_radius"]), goal_colors),
            "rays": Strips([np.stack([robot, end]) for end in g["ray_ends"]], ray_colors, 0.01),
            "humans": Circles(humans, g["human_radii"], (50, 90, 200)),
            "robot": Circles(robot[None], float(g["robot_radius"]), (240, 140, 30)),
            "sfm_force": Arrows(robot[None], g["sfm_force"][None], (220, 30, 30)),
            "velocities": Arrows(
                np.concatenate([robot[None], humans]),
                np.concatenate([g["robot_velocity"][None], g["human_velocities"]]),
                (20, 20, 20),
            ),
        }


TASK = SocialNavTask()
