"""``prefpipe repro --engine ray --address`` on a two-node Ray cluster (``ray.cluster_utils``:
a head and a worker node, one CPU each, on this host), and the worker node lost mid-item."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.cluster.conftest import (
    ancestors,
    cmdlines,
    finish,
    item_logs,
    objects_intact,
    same_outputs,
    smoke_copy,
    start,
    status_clean,
    unavailable,
    wait_until,
    where_ran,
    with_remotes,
)
from tests.repro.test_repro_e2e import _n_items
from tests.test_e2e import _sh

pytestmark = pytest.mark.cluster


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    try:
        from ray.cluster_utils import Cluster
    except ImportError:
        unavailable("no Ray: pip install -e '.[ray]'")
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    yield c
    c.shutdown()


def _node_ids(c: Any) -> list[str]:
    return [n.node_id for n in c.list_all_nodes()]


def _nodes(logs: dict[str, str]) -> dict[str, str]:
    """Item -> the Ray node id that ran it (first line of its log)."""
    out = {}
    for item, line in where_ran(logs).items():
        m = re.match(r"Ray node (\w+)", line)
        assert m, f"{item} did not run as a Ray task: {line}"
        out[item] = m[1]
    return out


def _ray_tasks(c: Any) -> dict[str, int]:
    """Node id -> how many of prefpipe's tasks Ray's own task list says it ran."""
    import ray
    from ray.util.state import list_tasks

    ray.init(address=c.address, ignore_reinit_error=True, log_to_driver=False)
    try:
        tasks = list_tasks(filters=[("name", "=", "run_captured")], limit=1000, detail=True)
    finally:
        ray.shutdown()
    counts: dict[str, int] = {}
    for t in tasks:
        if t.state == "FINISHED":
            counts[t.node_id] = counts.get(t.node_id, 0) + 1
    return counts


@pytest.mark.parametrize("shared_fs", [True, False], ids=["shared-fs", "no-shared-fs"])
def test_two_node_ray_matches_sequential(
    cluster: Any, sequential: Path, tmp_path: Path, shared_fs: bool
) -> None:
    cmd = ["prefpipe", "repro", "--engine", "ray", "--address", cluster.address, "--jobs", "2"]
    if shared_fs:
        repo = smoke_copy(tmp_path / "repo")
        _sh(["git", "init", "-q"], repo)
    else:
        repo, _ = with_remotes(tmp_path)
        cmd += ["--no-shared-fs", "--workdir", str(tmp_path / "work")]
    before = _ray_tasks(cluster)
    out = _sh(cmd, repo)
    n = _n_items(repo)
    assert f"{n} done (0 from cache), 0 failed, 0 skipped" in out, out[-3000:]
    if not shared_fs:
        assert f"{n} restored from the run-cache, 0 ran again here" in out, out[-3000:]
    nodes = _nodes(item_logs(repo))
    assert len(nodes) == n and set(nodes.values()) == set(_node_ids(cluster)), nodes
    after = _ray_tasks(cluster)
    ran = {k: after.get(k, 0) - before.get(k, 0) for k in after}
    assert sum(ran.values()) == n and all(ran[k] > 0 for k in _node_ids(cluster)), ran
    print("ray nodes:", {k[:8]: v for k, v in ran.items()})
    same_outputs(repo, sequential)
    status_clean(repo)


def test_ray_worker_node_lost_mid_item(cluster: Any, sequential: Path, tmp_path: Path) -> None:
    """The worker node is removed while an item runs on it, in the shared checkout: Ray runs
    the item once more on the head, the lost attempt's processes are gone (none writes on
    beside the retry), every item finishes, the cache holds only whole objects, and a second
    run has nothing left to do."""
    head = cluster.head_node.node_id
    worker = next(n for n in cluster.worker_nodes)
    raylet = worker.all_processes["raylet"][0].process.pid
    repo = smoke_copy(tmp_path / "repo")
    _sh(["git", "init", "-q"], repo)
    cmd = ["prefpipe", "repro", "--engine", "ray", "--address", cluster.address, "--jobs", "2"]
    p = start(cmd, repo, tmp_path / "first.out")

    def on_worker() -> tuple[str, int] | None:
        """An item whose stage runs on the worker node: its dvc process descends from the
        worker's raylet, and the stage's command (python -m stages.cli ...) from that dvc."""
        procs = cmdlines()
        up = {pid: ancestors(pid) for pid in procs}
        for pid, line in procs.items():
            m = re.search(r"repro --single-item (\S+)", line)
            if m and raylet in up[pid]:
                if any(pid in up[c] and "-m stages.cli" in procs[c] for c in procs):
                    return m[1], pid
        return None

    victim, pid = wait_until(on_worker, 900, "an item's stage on the worker node")  # type: ignore[misc]
    cluster.remove_node(worker)
    wait_until(lambda: pid not in cmdlines(), 60, "the lost attempt's dvc to end")
    rc, out = finish(p, tmp_path / "first.out")
    cluster.add_node(num_cpus=1)  # for any test after this one
    n = _n_items(repo)
    assert rc == 0, out[-3000:]
    assert f"{n} done (0 from cache), 0 failed, 0 skipped" in out, out[-3000:]
    logs = item_logs(repo)
    assert _nodes(logs)[victim] == head, logs[victim][:500]  # the retry ran on the head
    assert f"Running stage '{victim}'" in logs[victim]
    assert not [c for c in cmdlines().values() if "--single-item" in c]  # no orphans
    assert objects_intact(repo / ".dvc" / "cache") > 0
    same_outputs(repo, sequential)
    status_clean(repo)
    again = _sh(cmd, repo)
    assert f"0 of {n} matrix and foreach items" in again, again[-2000:]
    status_clean(repo)
