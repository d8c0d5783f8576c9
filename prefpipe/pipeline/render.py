"""render_queries: both clips of every query in ``human.render_rounds``, for people to label."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefpipe.clips import render_query_clips
from prefpipe.config import Params
from prefpipe.data import Rollouts
from prefpipe.io import atomic_path
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.queries import load_queries


def render_queries(
    params: Params, task_name: str, rollouts_path: Path, queries_path: Path, out_dir: Path
) -> dict[str, Any]:
    """Both clips of every query in ``human.render_rounds``, replayed from the stored seeds and
    actions (so a clip shows exactly the stored segment)."""
    rt = resolve_task(params, task_name)
    task, cfg = rt.task, rt.cfg
    rollouts = Rollouts.load(rollouts_path)
    queries = load_queries(queries_path)
    chosen = queries[queries["round"].isin(params.human.render_rounds)]
    with atomic_path(out_dir) as tmp:
        paths = render_query_clips(
            task,
            rollouts,
            chosen,
            cfg.segment_length,
            params.rollouts.seed,
            tmp,
            cfg.clip_fps,
            cfg.env_kwargs,
            cfg.clip_every,
        )
    return {
        "clips": len(paths),
        "queries": len(chosen),
        "rounds": list(params.human.render_rounds),
        "clip_seconds": cfg.segment_length / cfg.clip_fps,
    }
