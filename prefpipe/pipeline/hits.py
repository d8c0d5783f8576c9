"""export_hits: MTurk HIT input CSVs (one per rendered round) and the HIT HTML template."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefpipe.config import Params
from prefpipe.human.hits import write_hit_input_csv, write_hit_template
from prefpipe.human.published import hit_input_name
from prefpipe.io import atomic_path
from prefpipe.pipeline.queries import load_queries


def export_hits(
    params: Params, task_name: str, queries_path: Path, out_dir: Path
) -> dict[str, Any]:
    """MTurk HIT input CSVs (``round<r>.csv`` per rendered round: the record of what was
    published, which the label import checks answers against) and ``hit_template.html``."""
    queries = load_queries(queries_path)
    rows = {}
    with atomic_path(out_dir) as tmp:
        tmp.mkdir()
        for r in params.human.render_rounds:
            rows[f"round{r}"] = write_hit_input_csv(
                queries, params.human.base_url, task_name, r, tmp / hit_input_name(r)
            )
        write_hit_template(tmp / "hit_template.html", params.human.instructions)
    return {"hits": rows}
