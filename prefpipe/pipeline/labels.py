"""Step 4 (label): the labels the reward model learns from, and everything to compare them."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from prefpipe.config import Params
from prefpipe.data import DataError, Rollouts
from prefpipe.human.batch import answer_files
from prefpipe.human.mturk import import_answers
from prefpipe.human.published import Published, read_published
from prefpipe.io import atomic_path
from prefpipe.pairs import query_segments
from prefpipe.pipeline.items import label_source, resolve_task
from prefpipe.pipeline.oracles import heuristic_for, teachers_for
from prefpipe.pipeline.queries import load_queries
from prefpipe.tables import write_table
from prefpipe.teachers import label_shares


def label_queries(
    params: Params,
    task_name: str,
    seed: int,
    rollouts_path: Path,
    queries_path: Path,
    human_dir: Path,
    hits_dir: Path,
    out_dir: Path,
    labels_file: str,
) -> dict[str, Any]:
    """Step 4: the labels the reward model learns from, and everything to compare them.

    Writes into ``out_dir``: ``oracle.parquet`` (the answers of teacher ``label.teacher`` on
    R_H = R_beta + w R_p; its ``source`` is the teacher's name), ``teachers.parquet`` (every
    teacher of ``label.teachers`` on every query: query_id, teacher, pref_a, pref_b),
    ``heuristic.parquet`` (the error-free R_H oracle with the task's ties: what people and
    teachers are compared with), ``human.parquet`` and ``answers.parquet`` (answers imported
    from every file in ``human_dir``, aggregated per query; an answer counts only for a query
    that the HIT input CSVs in ``hits_dir``, the export's record, published), ``rejects.csv``
    (every input row that was not accepted, with its file, line and reason), and
    ``labels_file``: the chosen
    teacher's or the humans' labels, as the task's ``label_source`` says. People label the
    queries of one run seed, ``human.seed``: the other seeds' queries are other segments, so
    they keep the teacher. The metrics hold each teacher's :func:`label_shares`.
    """
    rt = resolve_task(params, task_name)
    rollouts = Rollouts.load(rollouts_path)
    queries = load_queries(queries_path)
    a, b = query_segments(rollouts, queries, rt.cfg.segment_length)
    heuristic = heuristic_for(rt)
    label_seed = params.label.seed + seed
    clean = heuristic.label(a, b, np.random.default_rng(label_seed))
    # Every teacher answers the same queries, each with the same seed (the oracle teacher's
    # draws are those of the paper's oracle).
    teachers = teachers_for(rt, params, rollouts)
    by_teacher = {n: t.label(a, b, np.random.default_rng(label_seed)) for n, t in teachers.items()}
    chosen = params.label.teacher
    noisy = by_teacher[chosen]
    # How many answers the preference decides: error-free R_H against error-free R_beta alone.
    beta_only = replace(heuristic, preference_weight=0.0).label(
        a, b, np.random.default_rng(label_seed)
    )
    strict = clean[:, 0] != 0.5
    flipped = strict & (beta_only != clean).any(axis=1)
    everyone = pd.concat(
        [
            pd.DataFrame(
                {
                    "query_id": queries["query_id"],
                    "teacher": n,
                    "pref_a": z[:, 0],
                    "pref_b": z[:, 1],
                }
            )
            for n, z in by_teacher.items()
        ],
        ignore_index=True,
    )

    def table(labels: np.ndarray, source: str) -> pd.DataFrame:
        return pd.DataFrame(
            {
                "query_id": queries["query_id"],
                "pref_a": labels[:, 0],
                "pref_b": labels[:, 1],
                "source": source,
                "return_a": heuristic.returns(a),
                "return_b": heuristic.returns(b),
            }
        )

    studied = seed == params.human.seed
    files = answer_files(human_dir) if studied else []  # a file it will not read is an error
    published = read_published(hits_dir) if studied else Published(hits_dir)
    imported = import_answers(
        files, queries, task_name, params.human.aggregate, published=published
    )
    human = imported.labels
    source = label_source(params, rt, seed)
    if source == "human":
        if human.empty:
            raise DataError(
                f"{human_dir}: task.{task_name}.label_source is 'human' but no accepted answer "
                f"was found in {len(files)} file(s); see the rejects file, or import MTurk batch "
                "results here"
            )
        used = human[["query_id", "pref_a", "pref_b"]].assign(source="human")
    else:
        used = table(noisy, chosen)
    with atomic_path(out_dir) as tmp:
        tmp.mkdir()
        write_table(table(noisy, chosen), tmp / "oracle.parquet")
        write_table(everyone, tmp / "teachers.parquet")
        write_table(table(clean, "heuristic"), tmp / "heuristic.parquet")
        write_table(human, tmp / "human.parquet")
        write_table(imported.answers, tmp / "answers.parquet")
        imported.rejects.to_csv(tmp / "rejects.csv", index=False)
        write_table(used, tmp / labels_file)
    return {
        "labels": len(used),
        "source": source,
        "teacher": chosen,
        "ties": int((used["pref_a"] == 0.5).sum()),
        "preference_flip_share": float(flipped.sum() / max(int(strict.sum()), 1)),
        "human_files": len(files),
        "human_published": len(published.hits),
        "human_rows": imported.n_rows,
        "human_accepted": len(imported.answers),
        "human_rejected": len(imported.rejects),
        "human_queries": len(human),
        "teachers": {n: label_shares(z, clean) for n, z in by_teacher.items()},
    }
