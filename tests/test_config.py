from __future__ import annotations

import copy
import math
import re
import shutil
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from prefpipe import config
from prefpipe.config import Omega, ParamsError, load_params, params_from_dict
from prefpipe.profiles import (
    compose,
    exp_set_params,
    profile_params,
    write_profile_params,
)
from prefpipe.validation import Section
from tests.conftest import ROOT, smoke_task_config

BASE = ROOT / "params.yaml"
BASE_DICT = yaml.safe_load(BASE.read_text())
PROFILES = sorted(p.stem for p in (ROOT / "profiles").glob("*.yaml"))
ONE_LINE = re.compile(r"^params\.yaml: [\w.\[\]]+( \+ \w+)?( = .+)?: \S.*$")


def _paths(d: object, prefix: tuple = ()) -> list[tuple]:
    """Every key path of a parsed YAML mapping, sections and leaves."""
    if not isinstance(d, dict):
        return []
    return [p for k, v in d.items() for p in [(*prefix, k), *_paths(v, (*prefix, k))]]


def _dotted(path: tuple) -> str:
    return ".".join(map(str, path))


def _get(d: dict, path: tuple):
    for k in path:
        d = d[k]
    return d


def _bad(d: dict, msg: str) -> str:
    with pytest.raises(ParamsError, match=msg) as err:
        params_from_dict(d, "params.yaml")
    assert "\n" not in str(err.value)
    return str(err.value)


def test_the_profiles_are_the_ones_the_readme_names() -> None:
    readme = (ROOT / "README.md").read_text()
    # profiles/ holds the product's profiles only; experiments' are in research/profiles/
    assert set(PROFILES) == {"default", "smoke", "paper", "reproduction"}
    assert [p for p in PROFILES if f"profiles/{p}.yaml" not in readme] == []


@pytest.mark.parametrize("profile", PROFILES)
def test_profiles_are_valid(profile: str) -> None:
    p = params_from_dict(profile_params(BASE, ROOT / "profiles" / f"{profile}.yaml"))
    assert p.profile == profile
    assert all(abs(o.beta + o.human - 1) < 1e-9 for o in p.omega_pairs)


def test_params_yaml_is_the_default_profile() -> None:
    default = profile_params(BASE, ROOT / "profiles" / "default.yaml")
    assert load_params(BASE) == params_from_dict(default)
    assert load_params(BASE).profile == "default"


def test_the_paper_and_smoke_profiles_hold_what_the_project_runs() -> None:
    paper = params_from_dict(profile_params(BASE, ROOT / "profiles" / "paper.yaml"))
    assert {t: paper.task_config(t).baseline_reward for t in paper.tasks} == {
        "lunar": "estimated",
        "social_nav": "env",
        "hopper": "estimated",
    }
    assert paper.seeds == (0, 1, 2) and paper.task_config("lunar").sweep_steps == 500_000
    base = load_params(BASE)
    assert {base.task_config(t).baseline_reward for t in base.task} == {"env"}
    assert {base.task_config(t).label_source for t in base.task} == {"oracle"}
    assert paper.scratch.tasks == ("lunar", "hopper") and base.scratch.tasks == ()
    smoke = params_from_dict(profile_params(BASE, ROOT / "profiles" / "smoke.yaml"))
    assert smoke.reward_model.epochs == 2 and smoke.task_config("hopper").ppo.batch_size == 64
    assert smoke.task_config("hopper").ppo.gamma == base.task_config("hopper").ppo.gamma


@pytest.mark.parametrize("profile", [p for p in PROFILES if p != "default"])
def test_profiles_hold_only_the_keys_that_differ_from_params_yaml(profile: str) -> None:
    overlay = yaml.safe_load((ROOT / "profiles" / f"{profile}.yaml").read_text())
    for path in _paths(overlay):
        value = _get(overlay, path)
        if not isinstance(value, dict):
            assert value != _get(BASE_DICT, path), f"{_dotted(path)} repeats params.yaml"


# --- every key required, every float finite, no unknown key ------------------------------


# task.<name> and label.teachers.<name> are named entries, not keys of a section.
REQUIRED = [
    p
    for p in _paths(BASE_DICT)
    if not (len(p) == 2 and p[0] == "task") and not (len(p) == 3 and p[:2] == ("label", "teachers"))
]


@pytest.mark.parametrize("path", REQUIRED, ids=_dotted)
def test_every_key_of_params_yaml_is_required(path: tuple) -> None:
    d = copy.deepcopy(BASE_DICT)
    del _get(d, path[:-1])[path[-1]]
    msg = _bad(d, "missing required key")
    assert msg == f"params.yaml: {_dotted(path)}: missing required key"


def test_a_deleted_key_is_an_error_not_a_default() -> None:
    d = copy.deepcopy(BASE_DICT)
    del d["reward_model"]["epochs"]
    _bad(d, r"^params.yaml: reward_model.epochs: missing required key$")


def test_no_model_field_has_a_default() -> None:
    sections = [c for c in vars(config).values() if isinstance(c, type) and issubclass(c, Section)]
    assert len(sections) >= 13
    for cls in sections:
        for name, field in cls.model_fields.items():
            assert field.is_required(), f"{cls.__name__}.{name} has a default"
    with pytest.raises(ParamsError, match="missing required key"):
        config.RewardModelConfig()


def _float_paths(model: BaseModel, prefix: tuple = ()) -> list[tuple]:
    """Key paths of every float-typed field (validated floats are floats, ints stay ints)."""
    out = []
    for name in type(model).model_fields:
        value = getattr(model, name)
        items = (
            value.items()
            if isinstance(value, dict)
            else enumerate(value)
            if isinstance(value, tuple)
            else [(None, value)]
        )
        for k, v in items:
            path = (*prefix, name) if k is None else (*prefix, name, k)
            if isinstance(v, BaseModel):
                out += _float_paths(v, path)
            elif isinstance(v, float):
                out.append(path)
    return out


FLOATS = _float_paths(load_params(BASE))


def test_the_float_keys_are_found() -> None:
    keys = {_dotted(p) for p in FLOATS}
    assert {"task.lunar.clip_fps", "task.lunar.ppo.gamma", "label.teachers.oracle.mistake"} <= keys
    assert {"omegas.0", "reward_model.weight_decay"} <= keys
    assert "task.lunar.baseline_steps" not in keys and "evaluate.seed" not in keys


@pytest.mark.parametrize("path", FLOATS, ids=_dotted)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_every_float_must_be_finite(path: tuple, bad: float) -> None:
    d = copy.deepcopy(BASE_DICT)
    _get(d, path[:-1])[path[-1]] = bad
    key = re.sub(r"\.(\d+)(?=\.|$)", r"[\1]", _dotted(path))
    msg = _bad(d, "must be a finite number")
    assert msg == f"params.yaml: {key} = {bad!r}: must be a finite number (not nan or inf)"


def test_nan_written_in_yaml_is_refused(tmp_path: Path) -> None:
    # lunar's is the first task's weight in params.yaml
    text = re.sub(
        r"preference_weight: [0-9.]+", "preference_weight: .nan", BASE.read_text(), count=1
    )
    (tmp_path / "params.yaml").write_text(text)
    with pytest.raises(ParamsError, match=r"task.lunar.preference_weight = nan: must be a finite"):
        load_params(tmp_path / "params.yaml")


@pytest.mark.parametrize(
    ("path", "allowed"),
    [
        ((), "audit, baseline, evaluate, human"),
        (("sweep",), "critic_warmup_steps, online, standardize"),
        (("task", "lunar", "ppo"), "batch_size, clip_range, ent_coef"),
    ],
)
def test_unknown_key_is_refused_with_the_allowed_ones(path: tuple, allowed: str) -> None:
    d = copy.deepcopy(BASE_DICT)
    _get(d, path)["onlien"] = 1
    key = re.sub(r"\.(\d+)", r"[\1]", _dotted((*path, "onlien")))
    msg = _bad(d, rf"^params.yaml: {re.escape(key)}: unknown key; expected one of {allowed}")
    assert ONE_LINE.match(msg)


def test_the_old_global_keys_are_gone(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["baseline"]["reward"] = "env"
    want = r"baseline.reward: unknown key; expected one of initial_queries, online, tail_fraction$"
    _bad(d, want)
    d = copy.deepcopy(smoke_dict)
    d["label"]["source"] = "oracle"
    _bad(d, r"label.source: unknown key; expected one of seed, teacher, teachers$")


def test_env_baseline_needs_beta_refit_queries(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["reward_model"]["beta_refit_queries"] = 0
    for name in d["tasks"]:
        d["task"][name]["baseline_reward"] = "estimated"
    params_from_dict(d, "params.yaml")  # R^_beta comes from train_baseline: 0 keeps it as it is
    d["task"]["hopper"]["baseline_reward"] = "env"
    _bad(d, r"reward_model.beta_refit_queries = 0: must be >= 1: task.hopper.baseline_reward env")


def test_errors_are_one_line_with_key_value_and_why(smoke_dict: dict) -> None:
    cases = [
        (("task", "lunar", "ppo", "gamma"), 1.5, "task.lunar.ppo.gamma = 1.5: must be in (0, 1]"),
        (("rollouts", "deterministic"), 1, "rollouts.deterministic = 1: expected true or false"),
        (("task", "lunar", "ppo", "net_arch"), [16, 0], "net_arch = (16, 0): sizes must be >= 1"),
        (("task", "hopper", "label_source"), "mturk", "must be one of 'oracle', 'human'"),
        (("baseline",), None, "baseline = None: expected a mapping of settings"),
        (("seeds",), [0, 0], "seeds = [0, 0]: seeds must be distinct"),
    ]
    for path, value, want in cases:
        d = copy.deepcopy(smoke_dict)
        _get(d, path[:-1])[path[-1]] = value
        msg = _bad(d, re.escape(want))
        assert ONE_LINE.match(msg), msg


def test_direct_construction_raises_params_error() -> None:
    with pytest.raises(ParamsError, match=r"^beta \+ human = 0.8: Omega_beta \+ Omega_H must be 1"):
        Omega(0.3, 0.5)
    assert Omega(0.25, 0.75) == load_params(BASE).omega_pairs[3] == Omega.from_human(0.75)
    cfg = smoke_task_config(ppo={"n_envs": 1}, env_kwargs={"max_episode_steps": 20})
    assert cfg.ppo.n_envs == 1 and cfg.env_kwargs == {"max_episode_steps": 20}
    with pytest.raises(ParamsError, match=r"^ppo.n_steps = 0: must be >= 1$"):
        smoke_task_config(ppo={"n_steps": 0})
    with pytest.raises(ValueError, match="frozen"):
        cfg.sweep_steps = 3  # type: ignore[misc]


def test_floats_accept_ints_and_yaml_exponents_but_omegas_refuse_ints(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["task"]["lunar"]["preference_weight"] = 2
    d["reward_model"]["weight_decay"] = "1e-05"  # PyYAML reads 1e-05 as a string
    p = params_from_dict(d)
    assert p.task_config("lunar").preference_weight == 2.0
    assert isinstance(p.task_config("lunar").preference_weight, float)
    assert p.reward_model.weight_decay == 1e-05
    d["task"]["lunar"]["ppo"]["n_envs"] = 2.0
    _bad(d, r"task.lunar.ppo.n_envs = 2.0: expected an integer")


# --- the existing checks -------------------------------------------------------------------


def test_omega_h_must_be_in_the_unit_interval(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["omegas"][1] = 1.5
    _bad(d, r"params.yaml: omegas\[1\] = 1.5: must be in \[0, 1\]")
    d["omegas"][1] = {"beta": 0.0, "human": 1.0}  # pairs are gone: Omega_beta = 1 - Omega_H
    _bad(d, r"params.yaml: omegas\[1\] = .*expected a number")


def test_the_removed_knobs_are_unknown_keys(smoke_dict: dict) -> None:
    # Rejected by experiments and removed, code and key: a params file that still sets one fails
    # on load, naming it, rather than running without it.
    cases = [
        (("task", "lunar"), "absorbing_cap", False),
        (("task", "lunar"), "sweep_online", {}),
        (("sweep",), "pessimism", 0.0),
        (("sweep", "online"), "deterministic_share", 0.0),
        (("baseline", "online"), "deterministic_share", 0.0),
    ]
    for path, key, value in cases:
        d = copy.deepcopy(smoke_dict)
        _get(d, path)[key] = value
        _bad(d, rf"params.yaml: {re.escape(_dotted((*path, key)))}: unknown key; expected one of ")


def test_mistake_range_and_the_old_error_rate_is_gone(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["label"]["teachers"]["oracle"]["mistake"] = 1.5
    _bad(d, r"label.teachers.oracle.mistake = 1.5: must be in \[0, 1\)")
    d = copy.deepcopy(smoke_dict)
    d["label"]["error_rate"] = 0.1
    _bad(d, r"label.error_rate: unknown key; expected one of seed, teacher, teachers$")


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
    d["task"]["lunar"]["baseline_reward"] = "learned"
    _bad(d, r"task.lunar.baseline_reward = 'learned': must be one of 'env', 'estimated'")


def test_duplicate_omega_and_missing_task_settings(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["omegas"].append(1.0)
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
    d["omegas"][1] = 1
    _bad(d, r"omegas\[1\] = 1: write it as 1.0")


# --- profiles as overlays ------------------------------------------------------------------


def test_compose_merges_mappings_and_replaces_lists_and_scalars() -> None:
    base = {"a": {"x": 1, "y": {"p": 1, "q": 2}}, "l": [1, 2, 3], "s": "base", "d": {"k": 1}}
    overlay = {"a": {"y": {"q": 20}, "z": 3}, "l": [9], "s": "over", "d": 5, "new": {"n": 1}}
    before = copy.deepcopy((base, overlay))
    assert compose(base, overlay) == {
        "a": {"x": 1, "y": {"p": 1, "q": 20}, "z": 3},
        "l": [9],
        "s": "over",
        "d": 5,
        "new": {"n": 1},
    }
    assert (base, overlay) == before  # neither input changed
    assert compose(base, {}) == base
    assert compose({"l": [{"a": 1}]}, {"l": [{"b": 2}]}) == {"l": [{"b": 2}]}


def test_write_profile_params_gives_a_full_params_file(tmp_path: Path) -> None:
    shutil.copy(BASE, tmp_path / "params.yaml")
    smoke = ROOT / "profiles" / "smoke.yaml"
    p = write_profile_params(tmp_path / "params.yaml", smoke, tmp_path / "params.yaml")
    assert (
        load_params(tmp_path / "params.yaml") == p == params_from_dict(profile_params(BASE, smoke))
    )
    assert p.profile == "smoke" and p.tasks == ("lunar", "social_nav", "hopper")


def test_a_bad_profile_names_its_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("task: {lunar: {ppo: {gamma: 2.0}}}\n")
    with pytest.raises(ParamsError, match=r"bad.yaml \(over .*params.yaml\): task.lunar.ppo.gamma"):
        exp_set_params(BASE, bad)
    with pytest.raises(ParamsError, match=r"nope\.yaml: file not found"):
        profile_params(BASE, tmp_path / "nope.yaml")


@pytest.mark.parametrize("profile", ["default", "smoke", "paper", "tricky"])
def test_exp_set_params_through_dvc_gives_the_composed_profile(
    profile: str, tmp_path: Path
) -> None:
    """What `make repro PROFILE=x` does: DVC applies the -S overrides to params.yaml in the
    experiment's workspace. Applied here with DVC's own function, the result must be compose()."""
    from dvc.utils.hydra import apply_overrides

    path = ROOT / "profiles" / f"{profile}.yaml"
    if profile == "tricky":  # quotes, commas, colons, a backslash, a new key, a YAML-1.1 float
        path = tmp_path / "tricky.yaml"
        tricky = {
            "human": {"instructions": "It's left, right: \"can't tell\" \\ ${x} a\\\n\\"},
            "reward_model": {"weight_decay": 1.0e-7},
            "task": {"lunar": {"env_kwargs": {"max_episode_steps": 20, "mode": "a b"}}},
            "omegas": [0.0, 0.5],
        }
        path.write_text(yaml.safe_dump(tricky))
    args = exp_set_params(BASE, path)
    assert args[::2] == ["-S"] * (len(args) // 2)
    shutil.copy(BASE, tmp_path / "params.yaml")
    apply_overrides(tmp_path / "params.yaml", args[1::2])
    assert load_params(tmp_path / "params.yaml") == params_from_dict(profile_params(BASE, path))
    if profile == "default":
        assert args == []


@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_runs_with_any_tasks(profile: str, tmp_path: Path) -> None:
    """A profile's scratch.tasks keep those that ``tasks`` runs (smoke's and paper's name lunar
    and hopper), so ``tasks: [<new task>]`` runs under every profile."""
    profile_path = ROOT / "profiles" / f"{profile}.yaml"
    for tasks in (["social_nav"], ["hopper", "social_nav"]):
        base = copy.deepcopy(BASE_DICT) | {"tasks": tasks}
        (tmp_path / "params.yaml").write_text(yaml.safe_dump(base))
        p = params_from_dict(profile_params(tmp_path / "params.yaml", profile_path))
        full = params_from_dict(profile_params(BASE, profile_path))
        assert p.tasks == tuple(tasks)
        assert p.scratch.tasks == tuple(t for t in full.scratch.tasks if t in tasks)
        args = exp_set_params(tmp_path / "params.yaml", profile_path)
        if full.scratch.tasks:
            assert f"++scratch.tasks={list(p.scratch.tasks)}" in args


def test_a_profiles_scratch_task_that_is_no_task_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "p.yaml").write_text("scratch: {tasks: [walker, lunar]}\n")
    with pytest.raises(ParamsError, match=r"scratch.tasks = 'walker': unknown task; available"):
        profile_params(BASE, tmp_path / "p.yaml")


def test_human_seed_must_be_a_run_seed(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["human"]["seed"] = 3
    _bad(d, r"human.seed = 3: must be one of seeds \(\[0\]\)")


def test_scratch_tasks_must_be_listed_tasks(smoke_dict: dict) -> None:
    d = copy.deepcopy(smoke_dict)
    d["tasks"] = ["lunar", "social_nav"]  # smoke's scratch.tasks: [lunar, hopper]
    msg = _bad(d, r"^params.yaml: scratch.tasks = 'hopper': must be one of tasks \(lunar, social")
    assert msg == "params.yaml: scratch.tasks = 'hopper': must be one of tasks (lunar, social_nav)"
    d["scratch"]["tasks"] = ["lunar", "lunar"]
    _bad(d, r"scratch.tasks = \['lunar', 'lunar'\]: list each task once$")
    d["scratch"]["tasks"] = []
    assert params_from_dict(d).scratch.tasks == ()
    d["scratch"]["initial_queries"] = 21
    _bad(d, r"scratch.initial_queries = 21: must be <= online.max_queries \(20\)$")
