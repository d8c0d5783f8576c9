from __future__ import annotations

import graphlib
import threading
import time
from pathlib import Path

import pytest

from prefpipe.repro.schedule import Interrupted, run_items


class FakeRunner:
    """Records order and concurrency; fails the items it is told to."""

    def __init__(self, fail: set[str] = frozenset(), delay: float = 0.05):
        self.fail, self.delay = fail, delay
        self.started: list[str] = []
        self.active = 0
        self.max_active = 0
        self.cancelled = False
        self.lock = threading.Lock()

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        with self.lock:
            self.started.append(item)
            self.active += 1
            self.max_active = max(self.max_active, self.active)
        time.sleep(self.delay)
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(
            f"Running stage '{item}'\nline\nboom\n"
            if item in self.fail
            else f"Running stage '{item}'\n"
        )
        with self.lock:
            self.active -= 1
        return 1 if item in self.fail else 0

    def cancel(self) -> None:
        self.cancelled = True


ITEMS = {
    "sweep@a": (),
    "sweep@b": (),
    "sweep@c": (),
    "evaluate@a": ("sweep@a",),
    "evaluate@b": ("sweep@b",),
    "evaluate@c": ("sweep@c",),
}


def test_items_wait_for_their_dependencies_and_jobs_bounds_concurrency(tmp_path: Path) -> None:
    r = FakeRunner()
    out = run_items(ITEMS, r, jobs=2, cwd=tmp_path, say=lambda m: None)
    assert sorted(out.done) == sorted(ITEMS)
    for item, deps in ITEMS.items():
        for d in deps:
            assert r.started.index(d) < r.started.index(item)
    assert r.max_active == 2


def test_a_failed_item_skips_its_dependents_only(tmp_path: Path) -> None:
    lines: list[str] = []
    out = run_items(ITEMS, FakeRunner(fail={"sweep@b"}), jobs=2, cwd=tmp_path, say=lines.append)
    assert set(out.failed) == {"sweep@b"} and "boom" in out.failed["sweep@b"]
    assert out.skipped == ["evaluate@b"]
    assert sorted(out.done) == ["evaluate@a", "evaluate@c", "sweep@a", "sweep@c"]
    assert any("failed" in line and "sweep@b" in line for line in lines)
    assert lines[-1].startswith("[6/6]")


class LosingRunner(FakeRunner):
    """An engine that loses one item (a Ray task that died after its retry, a killed job)."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        if item == "sweep@b":
            raise RuntimeError("worker node died")
        return super().run(item, cmd, cwd, log)


def test_an_item_the_engine_loses_fails_alone(tmp_path: Path) -> None:
    out = run_items(ITEMS, LosingRunner(), jobs=2, cwd=tmp_path, say=lambda m: None)
    assert set(out.failed) == {"sweep@b"} and "worker node died" in out.failed["sweep@b"]
    assert out.skipped == ["evaluate@b"] and len(out.done) == 4


def test_items_start_by_how_many_wait_for_them_then_by_name(tmp_path: Path) -> None:
    items = {"a": (), "b": (), "c": (), "x": ("c",), "y": ("x",)}
    lines: list[str] = []
    r = FakeRunner(delay=0.0)
    out = run_items(items, r, jobs=1, cwd=tmp_path, say=lines.append)
    # c has two items waiting for it, x one; a, b and y none. Among the ready items the first
    # in that order starts: x (once c is done) before a, a before y.
    assert r.started == ["c", "x", "a", "b", "y"]
    assert [line.split()[-1] for line in lines if "queued" in line] == ["c", "x", "a", "b", "y"]
    assert out.done == ["c", "x", "a", "b", "y"] and out.cached == []


def test_a_failure_skips_everything_downstream_in_order(tmp_path: Path) -> None:
    items = {"a": (), "b": ("a",), "c": ("b",), "d": ()}
    lines: list[str] = []
    out = run_items(items, FakeRunner(fail={"a"}), jobs=2, cwd=tmp_path, say=lines.append)
    assert out.failed.keys() == {"a"} and out.done == ["d"]
    assert out.skipped == ["b", "c"]
    assert [line.split()[-2:] for line in lines if "skipped" in line] == [
        ["skipped", "b"],
        ["skipped", "c"],
    ]


def test_an_item_waiting_for_an_unknown_item_never_starts(tmp_path: Path) -> None:
    items = {"a": (), "b": ("elsewhere",), "c": ("b",)}
    r = FakeRunner(delay=0.0)
    out = run_items(items, r, jobs=2, cwd=tmp_path, say=lambda m: None)
    assert r.started == ["a"] and out.done == ["a"]
    assert out.skipped == ["b", "c"] and not out.failed


def test_an_item_without_running_stage_in_its_log_counts_as_cached(tmp_path: Path) -> None:
    class Quiet(FakeRunner):
        def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(f"Stage '{item}' is cached - skipping run\n")
            return 0

    lines: list[str] = []
    out = run_items({"a": ()}, Quiet(), jobs=1, cwd=tmp_path, say=lines.append)
    assert out.done == ["a"] and out.cached == ["a"]
    assert lines[-1].split() == ["[1/1]", "cached", "a"]


def test_items_waiting_for_each_other_are_refused(tmp_path: Path) -> None:
    with pytest.raises(graphlib.CycleError):
        run_items({"a": ("b",), "b": ("a",)}, FakeRunner(), jobs=1, cwd=tmp_path, say=print)


def test_ctrl_c_cancels_the_engine_and_keeps_what_finished(tmp_path: Path) -> None:
    r = FakeRunner(delay=0.0)

    def say(line: str) -> None:
        if line.split()[-2:] == ["running", "sweep@b"]:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted) as stop:
        run_items(ITEMS, r, jobs=1, cwd=tmp_path, say=say)
    assert r.cancelled
    assert stop.value.outcome.done == ["sweep@a"]  # sweep items come before evaluate items
