"""A filmstrip (every k-th frame side by side, one PNG) and a short clip of one stored episode.

The paper's Figs. 4-5 show a rollout of pi_beta above one of the Omega_H = 1 policy from the
same seed. The episode is replayed from its reset seed and stored actions through the env's
own renderer, with :func:`prefpipe.clips.replay_windows` (which checks every replayed
observation against the stored one), so the pictures are of the episode that was measured.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from prefpipe.clips import replay_windows, write_clip
from prefpipe.data import Episode
from prefpipe.io import atomic_path
from prefpipe.tasks.base import Task

GAP = 4
"""White pixels between two frames of a strip."""


def strip_image(frames: Sequence[np.ndarray], height: int | None = None) -> np.ndarray:
    """Frames ``[H, W, 3]`` uint8 side by side, separated by white gaps, ``[h, w_total, 3]``.

    Args:
        height: scale every frame to this height (keeping its aspect); None keeps the size.
    """
    if not frames:
        raise ValueError("a filmstrip needs at least one frame")
    from PIL import Image

    tiles = []
    for f in frames:
        img = Image.fromarray(np.asarray(f, dtype=np.uint8))
        if height is not None and img.height != height:
            width = max(1, round(img.width * height / img.height))
            img = img.resize((width, height), Image.Resampling.LANCZOS)
        tiles.append(np.asarray(img.convert("RGB")))
    h = max(t.shape[0] for t in tiles)
    gap = np.full((h, GAP, 3), 255, np.uint8)
    parts: list[np.ndarray] = []
    for i, t in enumerate(tiles):
        if i:
            parts.append(gap)
        pad = h - t.shape[0]
        parts.append(np.pad(t, ((0, pad), (0, 0), (0, 0)), constant_values=255) if pad else t)
    return np.concatenate(parts, axis=1)


def render_filmstrip(
    task: Task,
    episode: Episode,
    env_seed: int,
    env_kwargs: Mapping[str, Any] | None,
    every_k: int,
    png_path: Path,
    mp4_path: Path,
    *,
    fps: float = 30.0,
    strip_height: int | None = 160,
) -> dict[str, Any]:
    """Replays ``episode`` and writes its filmstrip PNG and its clip mp4 (both atomically).

    Args:
        task: gives the env; it is made with ``render_mode="rgb_array"`` (Hopper renders
            through MuJoCo offscreen, EGL, as the query clips do).
        episode: the stored episode (its actions are replayed, its observations checked).
        env_seed: the seed the episode was reset with.
        env_kwargs: extra ``gymnasium.make`` arguments (``task.<name>.env_kwargs``).
        every_k: the strip shows steps 0, k, 2k, ... (and the last step).
        png_path: where the strip goes.
        mp4_path: where the clip of the whole episode goes (H.264, in real time: every s-th
            step, s = round(env fps / ``fps``)).
        strip_height: height of each frame in the strip, pixels (None: the renderer's).

    Returns:
        ``{"frames": <strip frames>, "steps": <episode steps>, "strip_steps": [...],
        "clip_every": s, "clip_fps": <the clip's frame rate>}``.

    Raises:
        DataError: the replay diverges from the stored episode (another seed or env_kwargs,
            or a non-deterministic env).
    """
    if every_k < 1:
        raise ValueError(f"every_k = {every_k}: must be >= 1")
    n = len(episode.act)
    # The clip plays in real time at about ``fps``: every s-th step of the env's own rate is
    # rendered (rendering, not physics, is the cost: MuJoCo's offscreen frames on a CPU).
    probe = task.make_env(env_kwargs)
    env_fps = float(probe.metadata.get("render_fps") or fps)
    probe.close()
    stride = max(1, round(env_fps / fps))
    steps = sorted({*range(0, n, every_k), n - 1})
    windows = [(0, n), *((t, 1) for t in steps)]
    clip, *singles = replay_windows(
        task, env_kwargs, env_seed, episode.act, windows, stride, expected_obs=episode.obs
    )
    strip = strip_image([f[0] for f in singles], strip_height)
    from PIL import Image

    with atomic_path(png_path) as tmp:
        Image.fromarray(strip).save(tmp, format="PNG", optimize=True)
    write_clip(clip, Path(mp4_path), env_fps / stride)
    return {
        "frames": len(steps),
        "steps": n,
        "strip_steps": steps,
        "clip_every": stride,
        "clip_fps": env_fps / stride,
    }
