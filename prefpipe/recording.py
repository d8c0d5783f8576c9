"""Rerun recordings (.rrd) of evaluation rollouts: geometry per step plus reward and metric curves.

Open one with ``rerun reports/recordings/<task>/<item>.rrd`` (the viewer ships with rerun-sdk).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr

from prefpipe.data import Episode
from prefpipe.io import atomic_path
from prefpipe.tasks import Task


def record_episodes(
    task: Task,
    episodes: Sequence[Episode],
    path: Path,
    recording_name: str,
    extra_scalars: Sequence[dict[str, np.ndarray]] | None = None,
) -> None:
    """Writes ``episodes`` to one .rrd file, one entity subtree per episode.

    Args:
        extra_scalars: per episode, named ``[T]`` series (e.g. the learned rewards) to plot too.
    """
    with atomic_path(path) as tmp:
        stream = rr.RecordingStream("prefpipe", recording_id=recording_name)
        stream.save(tmp)
        stream.send_recording_name(recording_name)
        for i, ep in enumerate(episodes):
            root = f"episode_{i}"
            steps = np.arange(len(ep.env_reward))
            series = {
                "env_reward": ep.env_reward,
                "preference_reward": task.preference_reward(ep.features),
            }
            if extra_scalars:
                series.update(extra_scalars[i])
            for name, values in series.items():
                stream.send_columns(
                    f"{root}/scalars/{name}",
                    indexes=[rr.TimeColumn("step", sequence=steps)],
                    columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
                )
            for name, track in task.draw(ep.features).items():
                stream.log(f"{root}/world/{name}_path", rr.LineStrips2D([track]), static=True)
                stream.send_columns(
                    f"{root}/world/{name}",
                    indexes=[rr.TimeColumn("step", sequence=steps)],
                    columns=rr.Points2D.columns(positions=track).partition([1] * len(track)),
                )
        stream.flush()
        stream.disconnect()
