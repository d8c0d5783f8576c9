"""Wall time of the sweep + evaluate items over a two-node Ray cluster against ``--jobs 1``.

Starts a Ray cluster of two nodes with one CPU each on this host (``ray.cluster_utils``), makes
two copies of a pipeline whose upstream stages are done, forces the sweep and evaluate items to
run again in each, once with ``prefpipe repro --jobs 1`` and once with ``prefpipe repro --engine
ray --address <cluster> --jobs 2``, prints both wall times and their ratio (ideal 0.5 on two
cores), and checks that both produced the same sweep artifacts (md5 in dvc.lock).

    python benchmarks/cluster_ratio.py            # the default profile: after a full dvc repro
    python benchmarks/cluster_ratio.py --smoke    # the smoke profile, one task (a few minutes)

The default profile's sweep takes about an hour of CPU per copy; ``--smoke`` runs the smoke
profile's upstream stages first in a temporary copy (not timed), which shows the plumbing and
Ray's per-item overhead more than the speed-up.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from parallel_sweep import _copy, _env, _hashes, _matrix_items, _timed

ROOT = Path(__file__).resolve().parents[1]


def _smoke_base(dst: Path, task: str) -> None:
    """A copy of the repo on the smoke profile for ``task``, every stage up to date."""
    sys.path.insert(0, str(ROOT))
    from tests.repro.test_repro_e2e import _smoke_params
    from tests.test_e2e import _copy_repo

    dst.mkdir()
    _copy_repo(dst)
    _smoke_params(dst, [task])
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    res = subprocess.run(["dvc", "repro"], cwd=dst, env=_env(), capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"dvc repro of the smoke profile failed:\n{res.stderr[-2000:]}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true", help="the smoke profile, one task")
    ap.add_argument("--task", default="lunar", help="--smoke: the task")
    args = ap.parse_args()
    from ray.cluster_utils import Cluster

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        if args.smoke:
            print(f"setting up: dvc repro of the smoke profile ({args.task}), not timed")
            _smoke_base(base, args.task)
        else:
            if not (ROOT / "dvc.lock").exists():
                raise SystemExit("run dvc repro first: this benchmark re-runs its sweep")
            base.mkdir()
            _copy(base)
        one, two = Path(tmp) / "jobs1", Path(tmp) / "ray2"
        for d in (one, two):
            shutil.copytree(base, d, symlinks=True)
        items = _matrix_items(one, [])
        print(f"{len(items)} sweep + evaluate items: {' '.join(items)}")
        t_one = _timed(["prefpipe", "repro", "--jobs", "1", "--force", *items], one)
        print(f"prefpipe repro --jobs 1:                   {t_one:8.1f} s")
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
        try:
            cluster.add_node(num_cpus=1)
            cluster.wait_for_nodes()
            cmd = ["prefpipe", "repro", "--engine", "ray", "--address", cluster.address]
            t_two = _timed([*cmd, "--jobs", "2", "--force", *items], two)
        finally:
            cluster.shutdown()
        print(f"prefpipe repro --engine ray, two nodes:    {t_two:8.1f} s")
        print(f"wall-time ratio two-node Ray / --jobs 1: {t_two / t_one:.3f}  (ideal 0.5)")
        same = _hashes(one) == _hashes(two)
        print(f"same sweep artifacts (md5 in dvc.lock): {same}")


if __name__ == "__main__":
    main()
