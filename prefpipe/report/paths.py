"""Path images, as the paper's Figs. 4-5: where one evaluation episode went, in one picture.

Drawn from the episode's Rerun recording (:func:`prefpipe.recording.read_scene`), which holds
the scene the task draws at every step: the scene's fixed parts (terrain and pad, floor, walls),
then each moving thing as a trail through its positions that fades from the start (pale) to the
end (full colour), with the thing itself drawn at a few evenly spaced steps (a multi-exposure).
2D scenes are seen as drawn (x, y); 3D ones from the side (x, z), as Hopper moves along x.
Arrows (forces, velocities) and the rays are not drawn: the picture is about where things were.

Two images drawn with the same ``bounds`` and ``scale`` have the same scale, so pi_beta's and
the Omega_H = 1 policy's paths compare side by side. Same scene, same PNG bytes.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle

from prefpipe.recording import Scene
from prefpipe.shapes import Arrows, Boxes, Capsules, Circles, Shape, Strips

NOT_DRAWN = ("rays",)
"""Entities left out besides every Arrows one (social navigation's range sensor)."""
EXPOSURES = 10
"""How many steps of an episode show the moving shapes themselves."""
DPI = 100
MAX_WIDTH_IN = 11.0
"""Widest image, inches; the height follows the scene's aspect (at least :data:`MIN_HEIGHT_IN`)."""
MIN_HEIGHT_IN = 1.6
MAX_HEIGHT_IN = 5.5
FLAT = 3.0
BACKGROUND = "white"

Bounds = tuple[float, float, float, float]
"""x0, x1, y0, y1 in world units (y: z for a 3D scene)."""


@dataclass(frozen=True)
class PathImage:
    """A path image and what it shows."""

    png: bytes
    bounds: Bounds
    """The world window the image spans edge to edge (no margins, no axes)."""
    size: tuple[int, int]
    """Width and height, pixels."""
    trails: Mapping[str, np.ndarray]
    """``<entity>`` (or ``<entity>/<k>`` for the k-th of several) -> ``[T, 2]`` the positions
    the trail passes through, one per step, in world units."""


def _rgb(colors: np.ndarray | tuple[int, ...], k: int = 0) -> tuple[float, float, float]:
    c = np.asarray(colors, dtype=float).reshape(-1, np.shape(colors)[-1] if np.ndim(colors) else 3)
    row = c[min(k, len(c) - 1)] if len(c) else np.array([120.0, 120.0, 120.0])
    return (row[0] / 255, row[1] / 255, row[2] / 255)


def _capsule_ends(s: Capsules) -> np.ndarray:
    """``[N, 2, 2]``: each capsule's two end-cap centres seen from the side (x, z)."""
    q = np.asarray(s.quaternions, float)  # xyzw
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    axis = np.stack(
        [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1
    )  # the rotated local +z
    start = np.asarray(s.translations, float)
    end = start + axis * np.asarray(s.lengths, float)[:, None]
    return np.stack([start[:, [0, 2]], end[:, [0, 2]]], axis=1)


def positions(shape: Shape) -> np.ndarray:
    """``[N, 2]``: where each instance of ``shape`` is (a disc's centre, a capsule's midpoint
    from the side, a strip's mean vertex)."""
    if isinstance(shape, Circles):
        return np.asarray(shape.centers, float).reshape(-1, 2)
    if isinstance(shape, Capsules):
        return _capsule_ends(shape).mean(axis=1)
    if isinstance(shape, Strips):
        pts = [np.asarray(s, float) for s in shape.strips]
        return np.array([p[:, [0, 2]].mean(0) if p.shape[1] == 3 else p.mean(0) for p in pts])
    if isinstance(shape, Boxes):
        return np.asarray(shape.centers, float)[:, [0, 2]]
    return np.asarray(shape.origins, float).reshape(-1, 2)


def moving(scene: Scene) -> dict[str, dict[int, Shape]]:
    """The per-step entities a path image draws (no arrows, nothing in :data:`NOT_DRAWN`)."""
    _, steps = scene
    return {
        k: v
        for k, v in steps.items()
        if k not in NOT_DRAWN and v and not isinstance(next(iter(v.values())), Arrows)
    }


def trails(scene: Scene) -> dict[str, np.ndarray]:
    """Each moving entity's positions step by step (the trail), one per instance (a strip's
    trail is its first strip's: the lander's body, not its legs; a capsule set's its first
    capsule's: Hopper's torso)."""
    out: dict[str, np.ndarray] = {}
    for name, by_step in moving(scene).items():
        pos = [positions(s) for s in by_step.values()]
        n = min(len(p) for p in pos)
        if isinstance(next(iter(by_step.values())), Strips | Capsules):
            n = min(n, 1)
        for k in range(n):
            out[name if n == 1 else f"{name}/{k}"] = np.array([p[k] for p in pos])
    return out


def _extent(shape: Shape) -> np.ndarray:
    """``[M, 2]`` points that bound ``shape`` seen as the image sees it."""
    if isinstance(shape, Strips):
        pts = [np.asarray(s, float) for s in shape.strips]
        return np.concatenate([p[:, [0, 2]] if p.shape[1] == 3 else p for p in pts])
    if isinstance(shape, Circles):
        c = np.asarray(shape.centers, float).reshape(-1, 2)
        r = np.broadcast_to(np.asarray(shape.radii, float), (len(c),))[:, None]
        return np.concatenate([c - r, c + r])
    if isinstance(shape, Capsules):
        ends = _capsule_ends(shape).reshape(-1, 2)
        r = np.repeat(np.asarray(shape.radii, float), 2)[:, None]
        return np.concatenate([ends - r, ends + r])
    return positions(shape)


def scene_bounds(scenes: Sequence[Scene], margin: float = 0.05) -> Bounds:
    """One window that holds every scene's fixed 2D parts and moving shapes (a 3D floor is
    left out: it is far wider than any path), with ``margin`` of its size on each side."""
    pts = []
    for scene in scenes:
        static, _ = scene
        pts += [_extent(s) for s in static.values() if not isinstance(s, Boxes)]
        pts += [_extent(s) for v in moving(scene).values() for s in v.values()]
    if not pts:
        return (0.0, 1.0, 0.0, 1.0)
    allp = np.concatenate(pts)
    (x0, y0), (x1, y1) = allp.min(0), allp.max(0)
    floor = [s for sc in scenes for s in sc[0].values() if isinstance(s, Boxes)]
    if floor:  # a side view shows the floor under the body
        y0 = min(y0, min(float((b.centers[:, 2] + b.half_sizes[:, 2]).max()) for b in floor))
    dx, dy = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
    return (x0 - margin * dx, x1 + margin * dx, y0 - margin * dy, y1 + margin * dy)


def _draw(ax: plt.Axes, shape: Shape, alpha: float, bounds: Bounds) -> None:
    if isinstance(shape, Strips):
        for k, s in enumerate(shape.strips):
            p = np.asarray(s, float)
            p = p[:, [0, 2]] if p.shape[1] == 3 else p
            ax.plot(p[:, 0], p[:, 1], color=_rgb(shape.colors, k), lw=1.2, alpha=alpha)
    elif isinstance(shape, Circles):
        c = np.asarray(shape.centers, float).reshape(-1, 2)
        r = np.broadcast_to(np.asarray(shape.radii, float), (len(c),))
        for k in range(len(c)):
            ax.add_patch(Circle(tuple(c[k]), float(r[k]), color=_rgb(shape.colors, k), alpha=alpha))
    elif isinstance(shape, Capsules):
        ends = _capsule_ends(shape)
        # a line as thick as the capsule: points per world unit from the axes' scale
        ppu = ax.bbox.width / (bounds[1] - bounds[0]) * 72 / DPI
        for k, e in enumerate(ends):
            lw = max(0.8, 2 * float(shape.radii[k]) * ppu)
            ax.plot(e[:, 0], e[:, 1], color=_rgb(shape.colors, k), lw=lw, alpha=alpha,
                    solid_capstyle="round")  # fmt: skip
    elif isinstance(shape, Boxes):  # a floor seen from the side: its top surface
        for k in range(len(shape.centers)):
            z = float(shape.centers[k, 2] + shape.half_sizes[k, 2])
            ax.fill_between([bounds[0], bounds[1]], [bounds[2], bounds[2]], [z, z],
                            color=_rgb(shape.colors, k), alpha=0.8, lw=0)  # fmt: skip


def path_image(scene: Scene, bounds: Bounds | None = None, scale: float | None = None) -> PathImage:
    """The path image of one episode's scene.

    Args:
        bounds: the world window (None: :func:`scene_bounds` of this scene alone); pass one
            window to every image that is to share a scale.
        scale: pixels per world unit (None: the window fills :data:`MAX_WIDTH_IN`).
    """
    b = bounds or scene_bounds([scene])
    w_units, h_units = b[1] - b[0], b[3] - b[2]
    ppu = scale if scale is not None else MAX_WIDTH_IN * DPI / w_units
    width = max(1, round(w_units * ppu))
    height = max(round(MIN_HEIGHT_IN * DPI), round(h_units * ppu))
    if height != round(h_units * ppu):  # a flat scene: widen the window to keep the scale
        h_units = height / ppu
        mid = (b[2] + b[3]) / 2
        b = (b[0], b[1], mid - h_units / 2, mid + h_units / 2)
    fig = plt.figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor=BACKGROUND)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(b[0], b[1])
    ax.set_ylim(b[2], b[3])  # the figure's size gives both axes the same scale
    ax.axis("off")
    static, _ = scene
    for s in static.values():
        _draw(ax, s, 1.0, b)
    # the moving shapes at a few steps, pale to full, then each trail on top
    for by_step in moving(scene).values():
        keys = list(by_step)
        picks = sorted({keys[round(i)] for i in np.linspace(0, len(keys) - 1, EXPOSURES)})
        for j, t in enumerate(picks):
            _draw(ax, by_step[t], 0.15 + 0.6 * j / max(1, len(picks) - 1), b)
    paths = trails(scene)
    for name, p in paths.items():
        if np.ptp(p, axis=0).max() < 1e-9:  # it did not move (a goal): no trail
            continue
        base = moving(scene)[name.split("/")[0]]
        color = _rgb(next(iter(base.values())).colors)
        if len(p) > 1:
            segs = np.stack([p[:-1], p[1:]], axis=1)
            fade = np.linspace(0.25, 1.0, len(segs))
            rgba = [(*color, a) for a in fade]
            ax.add_collection(LineCollection(list(segs), colors=rgba, linewidths=1.8, zorder=5))
        ax.plot(*p[0], marker="o", ms=4, mfc="white", mec=color, zorder=6)
        ax.plot(*p[-1], marker="o", ms=4, color=color, zorder=6)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, facecolor=BACKGROUND, metadata={"Software": None})
    plt.close(fig)
    return PathImage(buf.getvalue(), b, (width, height), paths)


def path_images(scenes: Sequence[Scene]) -> list[PathImage]:
    """One image per scene, all in one window at one scale (pi_beta beside Omega_H = 1): each
    half of :data:`MAX_WIDTH_IN` wide, or all of it for a flat scene (Hopper's side view, more
    than :data:`FLAT` times wider than high), which the report stacks."""
    bounds = scene_bounds(scenes)
    w, h = bounds[1] - bounds[0], bounds[3] - bounds[2]
    share = 1.0 if w > FLAT * h else 0.5
    scale = min(share * MAX_WIDTH_IN * DPI / w, MAX_HEIGHT_IN * DPI / h)
    return [path_image(s, bounds, scale) for s in scenes]
