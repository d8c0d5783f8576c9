"""Hopper-v5 (MuJoCo): the oracle prefers high jumps.

The paper (Sec. V-B) states the preference ("a human oracle is designed to prefer high jumps")
and the metric ("the average height across time-steps"; Table I: 0.97 m for the baseline,
1.10-1.16 m with preferences) but not R_p. Our definitions, from the observation (Hopper-v5
leaves out the x position: ``obs[0]`` is the torso height z, ``obs[1]`` its angle, ``obs[5]``
the forward velocity):

- metric: the mean torso height z over all steps, in metres;
- R_p(s_t) = min(max(z_t - 1.25, 0), 0.5): height above the standing height (1.25 m, where
  every episode starts), capped at 0.5 m. Standing tall or hopping low earns nothing, so R_p
  cannot be had by standing still; the cap keeps one lucky launch from outweighing a segment of
  steady hopping. R_p is never negative: the episode ends when the hopper falls (z < 0.7 or a
  tilt beyond 0.2 rad), and a negative term would make falling early pay (the sign pitfall of
  learned rewards on early-ending tasks); the env's own +1 per healthy step already makes
  falling cost.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from prefpipe.tasks.base import Bound, Task, TaskThresholds

if TYPE_CHECKING:
    from prefpipe.shapes import Shape

# MuJoCo picks its OpenGL backend when it is first imported: headless EGL (Mesa's libEGL,
# installed by `make system-deps`) unless the user chose another.
os.environ.setdefault("MUJOCO_GL", "egl")

_Z, _ANGLE, _VX = range(3)
STAND_HEIGHT = 1.25
"""Torso height at reset (m)."""
HEIGHT_CAP = 0.5
"""Most height above STAND_HEIGHT that R_p credits (m)."""
DT = 0.008
"""Hopper-v5's control time step (frame_skip 4 x 0.002 s)."""
_GEOM_PLANE, _GEOM_CAPSULE = 0, 3  # mujoco.mjtGeom values


class HopperTask(Task):
    name = "hopper"
    env_id = "Hopper-v5"
    feature_names = ("z", "angle", "vx")
    metric_name = "mean torso height"
    metric_unit = "m"
    outcomes: Mapping[str, str] = {"crash": "falls"}
    # Effect: half the paper's relative gain from Omega_H = 0 to 1 (Table I), (1.16 / 0.97 - 1)
    # / 2 = 9.8% (tests/test_checks.py recomputes it from prefpipe.checks.PAPER_TABLE_I).
    thresholds = TaskThresholds(
        effect_rel=0.098,
        kept=(Bound("crash_mean", "max_vs_base", 0.10), Bound("env_return_mean", "min_ratio", 0.8)),
        # Issue 9's bar (return >= 1,000, falls <= 10%) and ours: >= 2 m forward. Standing
        # still to the time limit earns the 1,000 from the healthy reward alone (measured: a
        # pi_beta on R^_beta passed the bar by standing, 0.35 m in 1,000 steps).
        competent=(
            Bound("env_return_mean", "min", 1000.0),
            Bound("crash_mean", "max", 0.10),
            Bound("distance_mean", "min", 2.0),
        ),
        baseline_reward="estimated",  # issue 9: "Hopper on R^_beta"
        competent_each=(Bound("crash_mean", "max", 0.25),),
        collapse=(Bound("crash_mean", "max_vs_base", 0.20),),
    )

    def features(self, obs: np.ndarray, infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        return np.asarray(obs[:, [0, 1, 5]], dtype=np.float32)

    def preference_reward(self, features: np.ndarray) -> np.ndarray:
        above = np.clip(features[..., _Z] - STAND_HEIGHT, 0.0, HEIGHT_CAP)
        return above.astype(np.float32)

    def metric(self, features: np.ndarray) -> float:
        if len(features) == 0:
            return float("nan")
        return float(np.mean(features[:, _Z]))

    def episode_stats(
        self, features: np.ndarray, env_rewards: np.ndarray, terminated: bool
    ) -> dict[str, float]:
        return {
            "length": float(len(env_rewards)),
            # Hopper terminates only when it falls (no longer healthy); named "crash" as in the
            # other tasks, so the report flags an Omega whose policies learn to fall early.
            "crash": float(terminated),
            "timeout": float(not terminated),
            "distance": float(np.sum(features[:, _VX]) * DT) if len(features) else 0.0,
            "max_height": float(np.max(features[:, _Z])) if len(features) else float("nan"),
        }

    def draw(self, features: np.ndarray) -> dict[str, np.ndarray]:
        x = np.cumsum(features[:, _VX]) * DT
        return {"torso": np.stack([x, features[:, _Z]], axis=1)}

    def draw_static(self, env: gym.Env) -> dict[str, Shape]:
        """The floor plane, as a thin box of the plane's size."""
        from prefpipe.shapes import Boxes

        u: Any = env.unwrapped
        planes = np.flatnonzero(u.model.geom_type == _GEOM_PLANE)
        if not len(planes):
            return {}
        size = u.model.geom_size[planes]
        half = np.stack([size[:, 0], size[:, 1], np.full(len(planes), 0.005)], axis=1)
        centers = u.data.geom_xpos[planes] - np.array([0.0, 0.0, 0.005])
        quats = np.tile([0.0, 0.0, 0.0, 1.0], (len(planes), 1))
        return {"floor": Boxes(centers, half, quats, (200, 225, 200))}

    def draw_step(self, env: gym.Env) -> dict[str, Shape]:
        """The body's capsule geoms at their MuJoCo poses (``geom_xpos``, ``geom_xmat``)."""
        import mujoco

        from prefpipe.shapes import Capsules

        u: Any = env.unwrapped
        caps = np.flatnonzero(u.model.geom_type == _GEOM_CAPSULE)
        mats = u.data.geom_xmat[caps].reshape(-1, 3, 3)
        radius, half_len = u.model.geom_size[caps, 0], u.model.geom_size[caps, 1]
        quats = np.empty((len(caps), 4))
        wxyz = np.empty(4)
        for k, mat in enumerate(u.data.geom_xmat[caps]):
            mujoco.mju_mat2Quat(wxyz, mat)
            quats[k] = wxyz[[1, 2, 3, 0]]
        # A MuJoCo capsule is centred on its pose along local z; Rerun's starts at one cap.
        start = u.data.geom_xpos[caps] - mats[:, :, 2] * half_len[:, None]
        colors = (u.model.geom_rgba[caps, :3] * 255).astype(np.uint8)
        return {"body": Capsules(start, quats, 2 * half_len, radius, colors)}


TASK = HopperTask()
