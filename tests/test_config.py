from __future__ import annotations

import copy

import pytest

from prefpipe.config import ParamsError, load_params, params_from_dict
from tests.conftest import ROOT


@pytest.mark.parametrize("profile", ["default", "smoke", "paper"])
def test_profiles_are_valid(profile: str) -> None:
    p = load_params(ROOT / "profiles" / f"{profile}.yaml")
    assert p.profile == profile
    assert all(abs(o.beta + o.human - 1) < 1e-9 for o in p.omegas)


def test_params_yaml_is_the_default_profile() -> None:
    assert load_params(ROOT / "params.yaml") == load_params(ROOT / "profiles" / "default.yaml")


def _bad(d: dict, msg: str) -> None:
    with pytest.raises(ParamsError, match=msg):
        params_from_dict(d, "params.yaml")


def test_omega_must_sum_to_one(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["omegas"][1] = {"beta": 0.3, "human": 0.5}
    _bad(d, r"params.yaml: omegas\[1\].*must be 1 \(got beta=0.3, human=0.5\)")


def test_error_rate_range(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["label"]["error_rate"] = 1.5
    _bad(d, r"label.error_rate = 1.5: must be in \[0, 1\)")


def test_unknown_task(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["tasks"] = ["lunar", "pong"]
    _bad(d, r"tasks = 'pong': unknown task; available: .*lunar")


def test_negative_budget(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["task"]["lunar"]["sweep_steps"] = -5
    _bad(d, r"task.lunar.sweep_steps = -5: must be >= 0")


def test_unknown_key_and_wrong_type(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["sweep"]["onlien"] = {}
    _bad(d, r"sweep.onlien: unknown key")
    d = copy.deepcopy(smoke_dict)
    d["queries"]["n_queries"] = "many"
    _bad(d, r"queries.n_queries = 'many': expected an integer")
    d = copy.deepcopy(smoke_dict)
    d["baseline"]["reward"] = "learned"
    _bad(d, r"baseline.reward = 'learned': must be one of 'env', 'estimated'")


def test_duplicate_omega_and_missing_task_settings(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["omegas"].append({"beta": 0.0, "human": 1.0})
    _bad(d, "listed once")
    d = copy.deepcopy(smoke_dict)
    del d["task"]["lunar"]
    _bad(d, "task.lunar.*missing settings")


def test_load_params_file_errors(tmp_path) -> None:
    with pytest.raises(ParamsError, match="file not found"):
        load_params(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("tasks: [lunar\n")
    with pytest.raises(ParamsError, match="not valid YAML"):
        load_params(bad)


def test_integer_omega_is_refused_with_how_to_write_it(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["omegas"][1] = {"beta": 0, "human": 1.0}
    _bad(d, r"omegas\[1\].beta = 0: write it as 0.0")
