"""Shapes a task draws for a Rerun scene (see :meth:`prefpipe.tasks.base.Task.draw_step`).

Plain data, no rerun import: the tasks build these in every stage's process, and only the
evaluate stage turns them into Rerun archetypes (:mod:`prefpipe.recording`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Color = tuple[int, int, int] | np.ndarray
"""One RGB(A) colour for every instance, or ``[N, 3|4]`` uint8, one per instance."""


@dataclass(frozen=True)
class Strips:
    """Polylines, each ``[n_i, D]`` (D = 2 or 3, world units); closed outlines repeat their
    first vertex. ``radius``: half the line width (None: the viewer's default)."""

    strips: Sequence[np.ndarray]
    colors: Color = (120, 120, 120)
    radius: float | None = None


@dataclass(frozen=True)
class Circles:
    """2D discs: ``centers`` ``[N, 2]``, ``radii`` ``[N]`` or one for all."""

    centers: np.ndarray
    radii: np.ndarray | float
    colors: Color = (120, 120, 120)


@dataclass(frozen=True)
class Arrows:
    """2D arrows: ``origins`` and ``vectors`` ``[N, 2]``."""

    origins: np.ndarray
    vectors: np.ndarray
    colors: Color = (200, 30, 30)


@dataclass(frozen=True)
class Capsules:
    """3D capsules from ``translations`` ``[N, 3]`` (the first end cap's centre) along the local
    +z axis of ``quaternions`` ``[N, 4]`` (xyzw) by ``lengths`` ``[N]``, of ``radii`` ``[N]``."""

    translations: np.ndarray
    quaternions: np.ndarray
    lengths: np.ndarray
    radii: np.ndarray
    colors: Color = (200, 150, 100)


@dataclass(frozen=True)
class Boxes:
    """3D boxes: ``centers``, ``half_sizes`` ``[N, 3]``, ``quaternions`` ``[N, 4]`` (xyzw)."""

    centers: np.ndarray
    half_sizes: np.ndarray
    quaternions: np.ndarray
    colors: Color = (200, 220, 200)


Shape = Strips | Circles | Arrows | Capsules | Boxes
