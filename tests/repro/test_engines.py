from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from prefpipe.repro.engines import EngineMissing, LocalRunner, SlurmRunner, make_runner
from prefpipe.repro.proc import GRACE_SECONDS, PYTHON, interrupt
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
    header, rest = log.read_text().split("\n", 1)
    assert header == f"prefpipe: ran on {socket.gethostname()}"  # no Slurm job: no job id
    lines = rest.splitlines()
    assert lines[0].split() == [sys.executable, "1"]
    assert lines[-1] == "prefpipe: the item's command ended: exit status 3"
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
    assert (tmp_path / LOG_DIR / "evaluate@a.log").read_text().splitlines()[1:] == ["evaluate@a"]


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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is not running
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def test_an_items_processes_end_when_its_worker_is_killed(tmp_path: Path) -> None:
    """A Ray worker killed with its node (SIGKILL: no handler runs) must not leave its item
    running, in a session of its own, beside the item's retry: run_captured's watchdog stops
    the item's whole group, grandchildren included."""
    pids = tmp_path / "pids"
    item = (
        "import os, subprocess, sys, time\n"
        "c = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
        f"open({str(pids)!r}, 'w').write(f'{{os.getpid()}} {{c.pid}}')\n"
        "time.sleep(120)\n"
    )
    worker = (
        "import sys\n"
        "from prefpipe.repro.engines import run_captured\n"
        f"run_captured([sys.executable, '-c', {item!r}], None)\n"
    )
    w = subprocess.Popen([sys.executable, "-c", worker])
    deadline = time.monotonic() + 60
    while not (pids.exists() and len(pids.read_text().split()) == 2):
        assert time.monotonic() < deadline and w.poll() is None, "the item did not start"
        time.sleep(0.1)
    leader, child = map(int, pids.read_text().split())
    assert _alive(leader) and _alive(child)
    w.send_signal(signal.SIGKILL)
    w.wait()
    # SIGINT, or SIGKILL after the grace period where SIGINT is ignored (a background job).
    deadline = time.monotonic() + GRACE_SECONDS + 15
    while _alive(leader) or _alive(child):
        assert time.monotonic() < deadline, "the item outlived its worker"
        time.sleep(0.1)


def test_slurm_options_reach_submitit_as_json_values(tmp_path: Path) -> None:
    """`prefpipe repro --slurm NAME=VALUE`: numbers and lists as JSON, the rest as strings,
    over the defaults (one CPU, 24 h)."""
    pytest.importorskip("submitit")
    from prefpipe_stages.repro import _name_value

    assert _name_value("timeout_min=120") == ("timeout_min", 120)
    assert _name_value("slurm_partition=cpu") == ("slurm_partition", "cpu")
    setup = 'slurm_setup=["source venv/bin/activate"]'
    assert _name_value(setup) == ("slurm_setup", ["source venv/bin/activate"])
    with pytest.raises(ValueError, match="NAME=VALUE"):
        _name_value("cpu")
    runner = SlurmRunner(folder=tmp_path, cluster="local", parameters={"timeout_min": 5})
    assert runner.executor._executor.parameters == {"cpus_per_task": 1, "timeout_min": 5}
