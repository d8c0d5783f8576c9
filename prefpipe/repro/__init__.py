"""Run the pipeline's stage items side by side, on local cores or a cluster, through DVC.

DVC runs stages one at a time, but releases its repo lock while a stage's command runs, so
several ``dvc --wait-for-lock repro --single-item <item>`` processes can share one workspace,
each recording its own item in dvc.lock and the run-cache. This package only schedules:

1. the stale matrix and foreach items and the stale stage items upstream of them
   (``dvc status`` decides: :mod:`.plan`), each as its own
   ``dvc --wait-for-lock repro --single-item`` process on an engine (:mod:`.engines`: local
   subprocesses, Ray, Slurm), an item starting once the items it depends on have succeeded
   (:mod:`.schedule`; a task's ``sweep`` items after its ``fit_reward``, an ``evaluate`` item
   after its ``sweep`` item; two tasks' baselines train side by side, and the per-task query
   clips render beside the sweeps);
2. a plain ``dvc repro`` for the stages that aggregate them (the report; :mod:`.driver`).

DVC still decides what is stale and records every result; nothing is run by hand and
committed. An item that fails does not stop the others (its dependents are skipped); Ctrl-C
stops every worker, and the stages' atomic writes leave no half-written output that looks whole.

Without a shared filesystem (:mod:`.isolated`), the driver pushes the upstream outputs and its
run-cache to the DVC remote (:mod:`.runcache`); each worker, started with the caller's command
(:class:`Worker`), clones the pushed commit, restores the item's ancestors from the run-cache
(``dvc repro --pull``), runs the item and pushes its run-cache (``dvc push --run-cache``); the
driver then restores every item from the run-cache (``dvc repro --pull --single-item``), which
records it in dvc.lock without running it again. Both sides record the run-cache entries of
what they push themselves: DVC records none for a stage with a ``cache: false`` file under
``outs``, where every stage keeps its metrics JSON.
"""

from prefpipe.repro.driver import parallel_repro
from prefpipe.repro.engines import EngineMissing
from prefpipe.repro.isolated import Isolated, IsolatedModeError, Worker, run_in_clone
from prefpipe.repro.proc import PYTHON
from prefpipe.repro.schedule import Outcome

__all__ = [
    "PYTHON",
    "EngineMissing",
    "Isolated",
    "IsolatedModeError",
    "Outcome",
    "Worker",
    "parallel_repro",
    "run_in_clone",
]
