"""What a parallel repro will run: the stale items of DVC's graph and what each waits for."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from prefpipe.repro.proc import dvc


@dataclass(frozen=True)
class Plan:
    """What a parallel repro will do."""

    upstream: tuple[str, ...]
    """Stage items upstream of the matrix, brought up to date first with plain dvc repro."""
    items: dict[str, tuple[str, ...]]
    """Stale matrix and foreach items, each with the items it waits for."""
    all_items: tuple[str, ...]
    """All matrix and foreach items (stale or not)."""
    needs: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Every stage item each stale item needs (upstream and matrix), for isolated workers."""
    sources: tuple[str, ...] = ()
    """Paths the selected stages read that no stage writes (code, params files, dvc.yaml)."""


def plan(
    root: Path, targets: Sequence[str] = (), force: bool = False, with_upstream: bool = False
) -> Plan:
    """Reads the DVC graph and status.

    Args:
        targets: restrict to these matrix or foreach items or stage names (all of them by
            default).
        force: treat every selected matrix or foreach item as stale (upstream stages are never
            forced).
        with_upstream: schedule the stage items upstream of the matrix too (the baselines of
            several tasks then train side by side); ``upstream`` is then empty.
    """
    import networkx as nx
    from dvc.repo import Repo

    item_stages = _item_stage_names(root)
    with Repo(str(root)) as repo:
        graph = repo.index.graph  # edges point from a stage to its dependencies
        names = {s: address(s, root) for s in graph.nodes}
        items = [s for s in graph.nodes if s.name.split("@")[0] in item_stages]
        if targets:
            items = [s for s in items if names[s] in targets or s.name.split("@")[0] in targets]
        below = {s: nx.descendants(graph, s) for s in items}
        selected = set(items).union(*below.values())
        sched = selected if with_upstream else set(items)
        deps = {
            names[s]: tuple(sorted(names[d] for d in nx.descendants(graph, s) if d in sched))
            for s in sched
        }
        upstream = {names[d] for d in selected - sched}
        needs = {names[s]: tuple(sorted(names[d] for d in below[s])) for s in items}
        written = {str(o.def_path) for st in graph.nodes for o in st.outs}
        sources = {"dvc.yaml"} | {
            str(d.def_path) for st in selected for d in st.deps if str(d.def_path) not in written
        }
    item_names = set(needs)
    if force:
        stale_items = item_names | stale(root, [d for d in deps if d not in item_names])
    else:
        stale_items = stale(root, list(deps))
    # An item downstream of a stale one will be stale once that one runs, though status cannot
    # say so yet (its inputs are still the old ones).
    grew = True
    while grew:
        grew = False
        for k, v in deps.items():
            if k not in stale_items and any(d in stale_items for d in v):
                stale_items.add(k)
                grew = True
    return Plan(
        upstream=tuple(sorted(upstream)),
        items={
            k: tuple(d for d in v if d in stale_items) for k, v in deps.items() if k in stale_items
        },
        all_items=tuple(sorted(item_names)),
        needs={k: v for k, v in needs.items() if k in stale_items},
        sources=tuple(sorted(sources)),
    )


def stale(root: Path, items: list[str]) -> set[str]:
    """The ``items`` that ``dvc status`` says are not up to date."""
    if not items:
        return set()
    out = dvc(["status", "--json", *items], root, capture=True)
    changed = json.loads(out or "{}")
    names = {k.split(":")[-1] for k in changed}
    return {i for i in items if i in names}


def _item_stage_names(root: Path) -> set[str]:
    """Stages whose items are scheduled one by one: ``matrix`` ones (task x seed, ...) and
    ``foreach`` ones (the per-task clips, HIT files and Z-test, which would otherwise run one
    after another in the closing ``dvc repro``: the clips of three tasks took 525 s so)."""
    spec = yaml.safe_load((root / "dvc.yaml").read_text())
    return {
        name for name, st in (spec.get("stages") or {}).items() if "matrix" in st or "foreach" in st
    }


def address(stage: Any, root: Path) -> str:
    """The stage's name as DVC's command line in ``root`` spells it (dvc's own ``addressing``
    is relative to the current directory)."""
    rel = os.path.relpath(stage.path, root)
    return stage.name if rel == "dvc.yaml" else f"{rel}:{stage.name}"
