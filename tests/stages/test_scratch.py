"""The scratch stage (the paper's Q3) through its Typer command, on the smoke profile."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import yaml

from prefpipe.config import load_params
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.models import load_reward
from prefpipe.pipeline.scratch import REWARD_HUMAN_FILE, scratch_seed
from prefpipe.reward_model import RewardEnsemble
from tests.stages.conftest import run


def _scheduled_queries(params: dict, task: str) -> int:
    """The queries the scratch schedule labels in ``task.<task>.baseline_steps`` steps, as
    train_with_preferences runs it: PPO learns in whole rollouts, so each chunk of
    ``update_every_steps`` (or the rest of the budget) rounds up to them."""
    s, cfg = params["scratch"], params["task"][task]
    rollout = cfg["ppo"]["n_envs"] * cfg["ppo"]["n_steps"]
    online, steps = s["online"], cfg["baseline_steps"]
    done, queries = 0, s["initial_queries"]
    while done < steps:
        done += math.ceil(min(online["update_every_steps"], steps - done) / rollout) * rollout
        queries = min(online["max_queries"], queries + online["queries_per_update"])
    return queries


def test_scratch_trains_on_the_teachers_reward_from_a_random_policy(workdir: Path) -> None:
    d, p = workdir, workdir / "params.yaml"
    res = run(
        "scratch",
        "--params",
        p,
        "--task",
        "lunar",
        "--seed",
        0,
        "--out",
        d / "scratch",
        "--curve",
        d / "plots" / "scratch" / "lunar-0.tsv",
        "--metrics",
        d / "metrics" / "scratch" / "lunar-0.json",
    )
    assert res.exit_code == 0, res.output
    params = yaml.safe_load(p.read_text())
    s = params["scratch"]
    m = json.loads((d / "metrics" / "scratch" / "lunar-0.json").read_text())
    assert m["queries"] == _scheduled_queries(params, "lunar") == s["online"]["max_queries"]
    assert m["steps"] >= params["task"]["lunar"]["baseline_steps"]
    assert 0 < m["ppo_seconds"] + m["fit_seconds"] <= m["wall_seconds"] + 0.05  # parts fit in it
    assert m["teacher"] == params["label"]["teacher"] and 0 <= m["final_val_accuracy"] <= 1
    assert {"ppo_seconds", "fit_seconds", "last50_oracle_return", "last50_env_return"} <= m.keys()

    out = d / "scratch"
    assert (out / "policy.json").is_file()
    model = load_reward(out / REWARD_HUMAN_FILE, resolve_task(load_params(p), "lunar"))
    assert isinstance(model, RewardEnsemble)
    fits = pd.read_csv(out / "reward_fits.tsv", sep="\t")
    # The fit on the initial queries, then one refit per batch of online queries.
    assert fits["queries"].iloc[0] == s["initial_queries"]
    assert fits["queries"].iloc[-1] == m["queries"]
    online = math.ceil((m["queries"] - s["initial_queries"]) / s["online"]["queries_per_update"])
    assert len(fits) == m["fits"] == 1 + online
    curve = pd.read_csv(d / "plots" / "scratch" / "lunar-0.tsv", sep="\t")
    assert len(curve) and {"step", "metric", "oracle_return", "queries"} <= set(curve.columns)
    assert curve["queries"].iloc[0] == s["initial_queries"]
    assert curve["queries"].is_monotonic_increasing and curve["queries"].max() <= m["queries"]


def test_scratch_is_seeded_apart_from_train_baseline() -> None:
    assert len({scratch_seed(s) for s in range(5)} | set(range(5))) == 10


def test_task_without_a_scratch_run_is_one_clear_error(workdir: Path, tmp_path: Path) -> None:
    params = yaml.safe_load((workdir / "params.yaml").read_text())
    params["scratch"]["tasks"] = []
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    res = run(
        "scratch",
        "--params",
        tmp_path / "params.yaml",
        "--task",
        "lunar",
        "--seed",
        0,
        "--out",
        tmp_path / "out",
        "--curve",
        tmp_path / "c.tsv",
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 2 and "--task 'lunar' is not in 'scratch.tasks' ([])" in res.output
    assert not (tmp_path / "out").exists() and not (tmp_path / "m.json").exists()
