"""The social navigation robot's control law: an action mixes its own push with the SFM force.

As in Marta et al. (ICRA 2023), Sec. V-B: ``a[0], a[1]`` ask for an acceleration and ``a[2]``
says how strongly the Social Force Model's force field on the robot acts. Used by
:meth:`~.social_nav.SocialNavEnv.step`.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-9


def robot_command(
    a: np.ndarray, f_sfm: np.ndarray, robot_max_accel: float, sfm_force_max: float
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The robot's acceleration terms for a clipped ``[3]`` action ``a`` and SFM force ``f_sfm``.

    Returns:
        ``(accel_cmd, applied, weight, alignment)``: the intended acceleration
        ``robot_max_accel * a[:2]`` ``[2]``; the SFM force that acts, ``weight`` times
        ``f_sfm`` clipped to norm ``sfm_force_max``, ``[2]``; ``weight = (a[2] + 1) / 2``; and
        the cosine between ``accel_cmd`` and ``f_sfm`` (0 when either is ~0).
    """
    f_norm = math.hypot(f_sfm[0], f_sfm[1])
    f_clipped = f_sfm * min(1.0, sfm_force_max / f_norm) if f_norm > _EPS else f_sfm
    weight = 0.5 * (a[2] + 1.0)
    accel_cmd = robot_max_accel * a[:2]
    applied = weight * f_clipped
    cmd_norm = math.hypot(accel_cmd[0], accel_cmd[1])
    alignment = (
        float(accel_cmd @ f_sfm) / (cmd_norm * f_norm) if cmd_norm > 1e-6 and f_norm > 1e-6 else 0.0
    )
    return accel_cmd, applied, weight, alignment
