"""Wall time of the sweep + evaluate matrix: `prefpipe repro --jobs N` against plain `dvc repro`.

Run it after a full `dvc repro` of the profile in params.yaml. It makes two copies of the repo
(code, dvc.lock, data, DVC cache), forces the matrix items to run again in each, once
sequentially (`dvc repro --force --single-item <every matrix item>`) and once with
`prefpipe repro --jobs N --force`, prints both wall times and their ratio (target <= 0.6 on two
cores), and checks that both produced the same artifacts (md5 in dvc.lock).

    python benchmarks/parallel_sweep.py [--jobs 2] [--targets sweep@social_nav-omega0-0 ...]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    return dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")


def _copy(dst: Path) -> None:
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dst / f)
    for d in ("data", "reports", ".dvc/cache"):
        if (ROOT / d).exists():
            shutil.copytree(ROOT / d, dst / d, dirs_exist_ok=True, symlinks=True)
    shutil.copy2(ROOT / "dvc.lock", dst / "dvc.lock")
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)


def _matrix_items(repo: Path, targets: list[str]) -> list[str]:
    out = subprocess.run(
        ["dvc", "stage", "list", "--name-only"],
        cwd=repo,
        env=_env(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    items = [s for s in out if s.split("@")[0] in ("sweep", "evaluate")]
    if targets:
        items = [s for s in items if s in targets]
    return sorted(items, key=lambda s: (s.split("@")[0] != "sweep", s))


def _hashes(repo: Path) -> dict[str, str]:
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    return {
        o["path"]: o["md5"]
        for st in lock["stages"].values()
        for o in st.get("outs", [])
        if o["path"].startswith("data/sweep/")
    }


def _timed(cmd: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=cwd, env=_env(), capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--targets", nargs="*", default=[])
    args = ap.parse_args()
    if not (ROOT / "dvc.lock").exists():
        raise SystemExit("run dvc repro first: this benchmark re-runs the matrix of that run")
    with tempfile.TemporaryDirectory() as tmp:
        seq, par = Path(tmp) / "seq", Path(tmp) / "par"
        for d in (seq, par):
            d.mkdir()
            _copy(d)
        items = _matrix_items(seq, args.targets)
        print(f"{len(items)} matrix items: {' '.join(items)}")
        t_seq = _timed(["dvc", "repro", "--force", "--single-item", *items], seq)
        print(f"plain dvc repro (sequential):  {t_seq:8.1f} s")
        t_par = _timed(["prefpipe", "repro", "--jobs", str(args.jobs), "--force", *items], par)
        print(f"prefpipe repro --jobs {args.jobs}:       {t_par:8.1f} s")
        print(f"wall-time ratio parallel / sequential: {t_par / t_seq:.3f}  (target <= 0.6)")
        same = _hashes(seq) == _hashes(par)
        print(f"same sweep artifacts (md5 in dvc.lock): {same}")


if __name__ == "__main__":
    main()
