"""A Slurm job lost mid-item, through submitit's local executor (moved out of make test: it
failed in both make test runs of one day's runs under -n 2, its canceller never finding the job,
and passed in each run alone; the real-Slurm case is in tests/cluster/test_slurm.py)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from prefpipe.repro.engines import SlurmRunner
from prefpipe.repro.proc import PYTHON
from prefpipe.repro.schedule import LOG_DIR, run_items


def test_a_slurm_job_lost_mid_item_fails_the_item_with_its_output_so_far(
    tmp_path: Path,
) -> None:
    """A job cancelled while its item runs (scancel, a node lost): the item fails, its log
    holds what the item printed and how the job ended; nothing is retried."""
    pytest.importorskip("submitit")
    runner = SlurmRunner(folder=tmp_path / "submitit", cluster="local", batch_seconds=0.1)
    code = "import time; print('halfway', flush=True); time.sleep(120)"
    live = tmp_path / "submitit" / "live" / "sweep@a.log"  # the item's output while it runs
    threading.Thread(target=lambda: _cancel_once(runner, live), daemon=True).start()
    items = {"sweep@a": (), "evaluate@a": ("sweep@a",), "sweep@b": ()}
    out = run_items(
        items,
        runner,
        jobs=2,
        cwd=tmp_path,
        say=lambda m: None,
        cmd_for=lambda i: [PYTHON, "-c", code if i == "sweep@a" else "print('ok')"],
        shared_fs=False,
    )
    assert list(out.failed) == ["sweep@a"] and out.skipped == ["evaluate@a"]
    assert out.done == ["sweep@b"]
    text = (tmp_path / LOG_DIR / "sweep@a.log").read_text()
    assert text.startswith("prefpipe: ran on") and "halfway" in text, text
    assert "without a result" in text and "the engine lost this item" in text, text
    assert "the engine lost this item" in out.failed["sweep@a"]


def _cancel_once(runner: SlurmRunner, live: Path) -> None:
    deadline = time.monotonic() + 60
    while not (live.exists() and "halfway" in live.read_text()):
        if time.monotonic() > deadline:
            return
        time.sleep(0.1)
    for job in runner._jobs:  # the job whose item writes ``live``: run_captured(cmd, cwd, live)
        if job.submission().args[2] == str(live):
            job.cancel()
