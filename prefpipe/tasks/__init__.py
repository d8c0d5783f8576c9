"""Task registry: every module in this package that defines ``TASK`` is a task."""

from __future__ import annotations

import importlib
import pkgutil
from functools import cache

from prefpipe.tasks.base import Task

__all__ = ["Task", "available_tasks", "get_task"]


@cache
def _discover() -> dict[str, Task]:
    found: dict[str, Task] = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name == "base":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        task = getattr(module, "TASK", None)
        if isinstance(task, Task):
            found[task.name] = task
    return found


def available_tasks() -> tuple[str, ...]:
    """Names of all tasks found in :mod:`prefpipe.tasks`."""
    return tuple(sorted(_discover()))


def get_task(name: str) -> Task:
    """Returns the task called ``name``.

    Raises:
        KeyError: with the list of available tasks.
    """
    tasks = _discover()
    if name not in tasks:
        raise KeyError(f"unknown task {name!r}; available: {', '.join(sorted(tasks))}")
    return tasks[name]
