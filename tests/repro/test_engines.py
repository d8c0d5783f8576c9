from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from prefpipe.repro.engines import EngineMissing, LocalRunner, SlurmRunner, make_runner
from prefpipe.repro.proc import PYTHON, interrupt
from prefpipe.repro.schedule import LOG_DIR, run_items


def test_missing_engine_is_one_clear_message(monkeypatch) -> None:
    import builtins

    real = builtins.__import__

    def no_ray(name, *a, **k):
        if name in ("ray", "submitit"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(EngineMissing, match=r"pip install 'prefpipe\[ray\]'"):
        make_runner("ray")
    with pytest.raises(EngineMissing, match=r"pip install 'prefpipe\[slurm\]'"):
        make_runner("slurm")


def test_slurm_engine_runs_items_through_submitit(tmp_path: Path) -> None:
    """No Slurm here: submitit's local executor runs the same job objects, pickled through its
    folder, that sbatch would; the worker's own Python and single-threaded env are used."""
    pytest.importorskip("submitit")
    runner = SlurmRunner(folder=tmp_path / "submitit", cluster="local", batch_seconds=0.5)
    code = "import os, sys; print(sys.executable, os.environ['OMP_NUM_THREADS']); sys.exit(3)"
    log = tmp_path / "logs" / "x.log"
    assert runner.run("x", [PYTHON, "-c", code], None, log) == 3
    assert log.read_text().split() == [sys.executable, "1"]
    # Items ready at the same time go in as one job array; their dependents in a later one.
    items = {"sweep@a": (), "sweep@b": (), "sweep@c": (), "evaluate@a": ("sweep@a",)}
    out = run_items(
        items,
        runner,
        jobs=3,
        cwd=tmp_path,
        say=lambda m: None,
        cmd_for=lambda i: [PYTHON, "-c", f"print('{i}')"],
        shared_fs=False,
    )
    assert sorted(out.done) == sorted(items) and not out.failed
    assert runner.arrays == [1, 3, 1]
    assert (tmp_path / LOG_DIR / "evaluate@a.log").read_text().strip() == "evaluate@a"


def _started(code: str) -> subprocess.Popen[bytes]:
    """A Python process in its own group that prints 'ready' once its handlers are set."""
    p = subprocess.Popen(
        [sys.executable, "-c", f"import signal, sys, time\n{code}\nprint('ready', flush=True)\n"
         "time.sleep(60)"],
        stdout=subprocess.PIPE,
        start_new_session=True,
    )  # fmt: skip
    assert p.stdout is not None and p.stdout.readline() == b"ready\n"
    return p


def test_interrupt_sends_sigint_then_sigkill_after_the_grace_period() -> None:
    polite = _started("signal.signal(signal.SIGINT, lambda *a: sys.exit(7))")
    stubborn = _started("signal.signal(signal.SIGINT, signal.SIG_IGN)")
    t0 = time.monotonic()
    interrupt([polite, stubborn], grace=1.0)
    assert polite.wait(timeout=5) == 7  # stopped by SIGINT, cleanly
    assert stubborn.wait(timeout=5) == -9  # ignored SIGINT: killed once the grace ran out
    assert 0.9 <= time.monotonic() - t0 < 5


def test_local_runner_cancel_stops_the_running_item_and_starts_no_more(tmp_path: Path) -> None:
    runner = LocalRunner()
    rcs: list[int] = []
    # The item takes SIGINT's default action even where pytest runs with SIGINT ignored (a
    # background job of a non-interactive shell, whose children inherit the ignore): cancel's
    # SIGINT must stop it, not the SIGKILL after the grace period.
    cmd = [
        PYTHON,
        "-c",
        "import signal, time; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "print('up', flush=True); time.sleep(60)",
    ]
    log = tmp_path / "a.log"
    thread = threading.Thread(target=lambda: rcs.append(runner.run("a", cmd, tmp_path, log)))
    thread.start()
    deadline = time.monotonic() + 20
    while not (log.exists() and "up" in log.read_text()):
        assert time.monotonic() < deadline, "the item did not start"
        time.sleep(0.05)
    t0 = time.monotonic()
    runner.cancel()
    thread.join(timeout=10)
    assert rcs and rcs[0] != 0 and time.monotonic() - t0 < 10
    assert runner.run("b", cmd, tmp_path, tmp_path / "b.log") == 130
