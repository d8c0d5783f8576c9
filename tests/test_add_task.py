"""A user adds a task as README's "Add a task" says, and nothing else: one module, one params
block, the name in ``tasks``, a block in profiles/smoke.yaml, data/human/<name>/.gitkeep. The
real ``dvc repro`` of the smoke profile then runs it end to end in a temporary copy of the repo:
its report section with the checks its one seed decides, its metrics files and recordings."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest
import yaml

from tests.test_e2e import _copy_repo, _sh

pytestmark = pytest.mark.e2e

NAME = "cart_left"
# InvertedPendulum-v5 ships with Gymnasium (MuJoCo), has a Box action space as the pipeline
# needs (CartPole's is discrete), and ends early: a random policy drops the pole in ~5 steps.
MODULE = '''"""InvertedPendulum-v5 (MuJoCo): the oracle prefers the cart left of centre.

A made-up preference for tests/test_add_task.py, from the observation (obs[0] is the cart
position x, obs[1] the pole angle):

- metric: the share of steps with the cart left of centre (x < 0), in %;
- R_p(s_t) = min(max(-x_t, 0), 0.5): distance left of centre, capped; never negative, so that
  dropping the pole early does not pay. The episode ends when the pole tilts beyond 0.2 rad.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from prefpipe.tasks.base import Task

os.environ.setdefault("MUJOCO_GL", "egl")  # headless MuJoCo rendering, as hopper's


class CartLeftTask(Task):
    name = "cart_left"
    env_id = "InvertedPendulum-v5"
    feature_names = ("x", "angle")
    metric_name = "steps left of centre"
    metric_unit = "%"
    outcomes: Mapping[str, str] = {"crash": "pole drops", "timeout": "time-out"}

    def features(self, obs: np.ndarray, infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        return np.asarray(obs[:, :2], dtype=np.float32)

    def preference_reward(self, features: np.ndarray) -> np.ndarray:
        return np.clip(-features[..., 0], 0.0, 0.5).astype(np.float32)

    def metric(self, features: np.ndarray) -> float:
        if len(features) == 0:
            return float("nan")
        return float(100.0 * np.mean(features[:, 0] < 0))

    def episode_stats(
        self, features: np.ndarray, env_rewards: np.ndarray, terminated: bool
    ) -> dict[str, float]:
        return {
            "length": float(len(env_rewards)),
            "crash": float(terminated),  # the pole dropped
            "timeout": float(not terminated),
        }

    def draw(self, features: np.ndarray) -> dict[str, np.ndarray]:
        return {"cart": np.stack([features[:, 0], np.zeros(len(features))], axis=1)}


TASK = CartLeftTask()
'''


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def _add_task(repo: Path) -> None:
    """README's "Add a task", steps 1-3, as a user does them."""
    (repo / "prefpipe" / "tasks" / f"{NAME}.py").write_text(MODULE)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    block = copy.deepcopy(params["task"]["hopper"])  # "copy hopper's for a MuJoCo task"
    block["preference_weight"] = 2.0
    params["task"][NAME] = block
    params["tasks"] = [NAME]
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    smoke = yaml.safe_load((repo / "profiles" / "smoke.yaml").read_text())
    smoke["task"][NAME] = copy.deepcopy(smoke["task"]["hopper"])
    (repo / "profiles" / "smoke.yaml").write_text(yaml.safe_dump(smoke, sort_keys=False))
    (repo / "data" / "human" / NAME).mkdir(parents=True)
    (repo / "data" / "human" / NAME / ".gitkeep").write_text("")


def test_a_task_added_with_one_module_and_one_params_block_runs_end_to_end(
    tmp_path: Path,
) -> None:
    repo = tmp_path / "repo"
    repo.mkdir()
    _copy_repo(repo)
    before = _files(repo)
    _add_task(repo)
    after = _files(repo)
    edited = {f for f in before.keys() | after.keys() if before.get(f) != after.get(f)}
    assert edited == {
        f"prefpipe/tasks/{NAME}.py",
        "params.yaml",
        "profiles/smoke.yaml",
        f"data/human/{NAME}/.gitkeep",
    }
    # The smoke profile composed into params.yaml by the copy's own code (it knows the task).
    compose = (
        "from prefpipe.profiles import write_profile_params as w; "
        "w('params.yaml', 'profiles/smoke.yaml', 'params.yaml')"
    )
    _sh([sys.executable, "-c", compose], repo)
    _sh(["git", "init", "-q"], repo)

    _sh(["dvc", "repro"], repo)

    params = yaml.safe_load((repo / "params.yaml").read_text())
    assert params["tasks"] == [NAME] and params["scratch"]["tasks"] == []  # smoke's: lunar, hopper
    assert params["seeds"] == [0] and params["omegas"] == [0.0, 1.0]
    checks = json.loads((repo / "reports/metrics/checks.json").read_text())[NAME]
    for name in ("shape", "baseline_kept", "no_collapse"):  # one seed decides these
        assert checks[name]["pass"] in (True, False), (name, checks[name])
    for name in ("effect", "preference_moved"):  # paired intervals need 2 seeds
        assert checks[name]["pass"] is None and "1 seed" in checks[name]["why"]
    assert checks["competent_baseline"]["pass"] is None  # the task sets no competence bar
    assert "crash_mean <= pi_beta + 0.1" in checks["baseline_kept"]["rule"]

    html = (repo / "reports/index.html").read_text()
    assert f"<h2>Task <code>{NAME}</code> (InvertedPendulum-v5)</h2>" in html
    assert "pole drops" in html and "steps left of centre" in html
    summary = json.loads((repo / f"reports/metrics/summary/{NAME}.json").read_text())
    assert set(summary) >= {"pi_beta", "wH0.0", "wH1.0"}
    for path in [
        f"reports/metrics/evaluate_baseline/{NAME}-0.json",
        *[f"reports/metrics/evaluate/{NAME}-{h}-0.json" for h in (0.0, 1.0)],
        f"reports/front/{NAME}.tsv",
        f"reports/recordings/baseline/{NAME}-0.rrd",
        *[f"reports/recordings/{NAME}-{h}-0.rrd" for h in (0.0, 1.0)],
    ]:
        assert (repo / path).is_file() and (repo / path).stat().st_size > 0, path
    ev = json.loads((repo / f"reports/metrics/evaluate/{NAME}-1.0-0.json").read_text())
    assert 0.0 <= ev["crash_mean"] <= 1.0 and 0.0 <= ev["metric"] <= 100.0
