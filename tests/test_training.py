"""Policy folders (save, load, export) and env seeding."""

from __future__ import annotations

import base64
import contextlib
import json
import pickle
import re
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

from prefpipe.config import Params, TaskConfig
from prefpipe.data import DataError, Rollouts
from prefpipe.policy_io import (
    OPTIMIZER_FILE,
    SPEC_FILE,
    VECNORMALIZE_FILE,
    WEIGHTS_FILE,
    export_sb3_zip,
    load_policy,
    save_policy,
)
from prefpipe.tasks import get_task
from prefpipe.training import (
    RelabelingPPO,
    make_ppo,
    make_venv,
    seed_envs,
    train_with_preferences,
)

LUNAR = get_task("lunar")
STEPS = 2 * 16 * 8  # eight PPO updates of 2 envs x 16 steps


@pytest.fixture
def cfg(smoke_params: Params) -> TaskConfig:
    """The smoke profile's LunarLander settings, with a 16-unit net and 16-step rollouts."""
    base = smoke_params.task_config("lunar")
    ppo = base.ppo.model_copy(
        update={"n_envs": 2, "n_steps": 16, "batch_size": 16, "n_epochs": 2, "net_arch": (16,)}
    )
    return base.model_copy(update={"ppo": ppo})


def _trained(cfg: TaskConfig, seed: int = 0) -> tuple[RelabelingPPO, VecEnv]:
    venv, _ = make_venv(LUNAR, cfg)
    model = make_ppo(venv, cfg.ppo, seed)
    seed_envs(venv, seed)
    model.learn(STEPS)
    return model, venv


@pytest.fixture
def saved(cfg: TaskConfig, tmp_path: Path) -> tuple[RelabelingPPO, Path]:
    model, venv = _trained(cfg)
    save_policy(model, venv, tmp_path / "policy")
    return model, tmp_path / "policy"


def _obs(n: int = 32) -> np.ndarray:
    rng = np.random.default_rng(1)
    return rng.uniform(-1, 1, size=(n, 8)).astype(np.float32)


def _assert_same_tensors(a: Any, b: Any) -> None:
    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same_tensors(a[k], b[k])
    elif isinstance(a, list | tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same_tensors(x, y)
    else:
        assert a == b


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# --- round trip -----------------------------------------------------------------------------


def test_load_equals_sb3_load_in_actions_and_in_continued_training(
    cfg: TaskConfig, tmp_path: Path
) -> None:
    model, venv = _trained(cfg)
    save_policy(model, venv, tmp_path / "policy")
    model.save(tmp_path / "sb3.zip")  # what the pipeline loaded before, with PPO.load
    obs = _obs()

    def load_train(load: Callable[[VecEnv], RelabelingPPO]) -> tuple[RelabelingPPO, np.ndarray]:
        venv, _ = make_venv(LUNAR, cfg)
        m = load(venv)
        sampled, _ = m.predict(obs, deterministic=False)  # the global RNG, as seeded by loading
        m.set_random_seed(7)  # what the sweep does after loading pi_beta
        seed_envs(venv, 7)
        m.learn(cfg.ppo.n_steps * cfg.ppo.n_envs, reset_num_timesteps=False)  # one update
        return m, sampled

    ours, ours_sampled = load_train(lambda v: load_policy(tmp_path / "policy", v))
    sb3, sb3_sampled = load_train(lambda v: RelabelingPPO.load(tmp_path / "sb3.zip", v, "cpu"))
    np.testing.assert_array_equal(ours_sampled, sb3_sampled)
    assert ours.num_timesteps == sb3.num_timesteps == STEPS + 32
    assert ours._n_updates == sb3._n_updates
    _assert_same_tensors(ours.policy.state_dict(), sb3.policy.state_dict())
    _assert_same_tensors(ours.policy.optimizer.state_dict(), sb3.policy.optimizer.state_dict())
    assert not torch.equal(ours.policy.action_net.weight, model.policy.action_net.weight)


def test_loaded_policy_acts_like_the_saved_one(saved: tuple[RelabelingPPO, Path], cfg) -> None:
    model, folder = saved
    loaded = load_policy(folder, make_venv(LUNAR, cfg)[0], training=False)
    obs = _obs()
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    _assert_same_tensors(loaded.policy.state_dict(), model.policy.state_dict())
    _assert_same_tensors(loaded.policy.optimizer.state_dict(), model.policy.optimizer.state_dict())
    assert loaded.policy.optimizer.state  # Adam's moments were kept, not reset


def test_vecnormalize_statistics_round_trip(cfg: TaskConfig, tmp_path: Path) -> None:
    cfg = cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"normalize_obs": True})})
    model, venv = _trained(cfg)
    save_policy(model, venv, tmp_path / "policy")
    assert (tmp_path / "policy" / VECNORMALIZE_FILE).is_file()
    saved_rms = unwrap_vec_normalize(venv).obs_rms
    for training in (False, True):
        venv2, _ = make_venv(LUNAR, cfg)
        loaded = load_policy(tmp_path / "policy", venv2, training=training)
        norm = unwrap_vec_normalize(venv2)
        np.testing.assert_array_equal(norm.obs_rms.mean, saved_rms.mean)
        np.testing.assert_array_equal(norm.obs_rms.var, saved_rms.var)
        assert norm.obs_rms.count == saved_rms.count > STEPS
        assert norm.training is training
        obs = _obs()
        np.testing.assert_array_equal(norm.normalize_obs(obs), venv.normalize_obs(obs))
        np.testing.assert_array_equal(
            loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
        )


def test_the_same_model_gives_the_same_bytes(saved, tmp_path: Path, cfg) -> None:
    model, folder = saved
    save_policy(model, make_venv(LUNAR, cfg)[0], tmp_path / "again")
    assert _files(folder) == _files(tmp_path / "again")
    assert set(_files(folder)) == {SPEC_FILE, WEIGHTS_FILE, OPTIMIZER_FILE}
    venv, _ = make_venv(LUNAR, cfg)
    save_policy(load_policy(folder, venv), venv, tmp_path / "reloaded")  # load is lossless
    assert _files(folder) == _files(tmp_path / "reloaded")


def test_make_venv_and_seed_envs_seed_env_i_with_1000_seed_plus_i(cfg: TaskConfig) -> None:
    venv, _ = make_venv(LUNAR, cfg)
    make_ppo(venv, cfg.ppo, seed=3)  # SB3 seeds the envs with 3 + i here, seed_envs replaces it
    seed_envs(venv, 3)
    obs = venv.reset()
    for i in range(cfg.ppo.n_envs):
        expected, _ = LUNAR.make_env(cfg.env_kwargs).reset(seed=3000 + i)
        np.testing.assert_array_equal(obs[i], expected)


# --- no unpickling ---------------------------------------------------------------------------

_opened: list[str] | None = None


def _record_opens(event: str, args: tuple[Any, ...]) -> None:
    if _opened is not None and event == "open" and isinstance(args[0], str | bytes | Path):
        _opened.append(str(Path(args[0].decode() if isinstance(args[0], bytes) else args[0])))


sys.addaudithook(_record_opens)  # for the whole session (hooks cannot be removed); idle by default


class _TouchOnUnpickle:
    """Unpickling this opens (creates) ``marker``: a harmless stand-in for os.system."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self) -> tuple[Any, ...]:
        return open, (self.marker, "w")


def _crafted_sb3_zip(model: PPO, path: Path, marker: Path) -> None:
    """A real SB3 zip of ``model`` whose ``clip_range`` entry unpickles into a file write."""
    model.save(path.with_suffix(".orig.zip"))
    with zipfile.ZipFile(path.with_suffix(".orig.zip")) as zin, zipfile.ZipFile(path, "w") as zout:
        for name in zin.namelist():
            content = zin.read(name)
            if name == "data":
                data = json.loads(content)
                payload = base64.b64encode(pickle.dumps(_TouchOnUnpickle(marker))).decode()
                data["clip_range"] = {":type:": "<class 'function'>", ":serialized:": payload}
                content = json.dumps(data).encode()
            zout.writestr(name, content)
    path.with_suffix(".orig.zip").unlink()


def test_a_crafted_sb3_zip_in_the_folder_is_never_opened(saved, tmp_path: Path, cfg) -> None:
    global _opened
    model, folder = saved
    # The payload is live: SB3's own load runs it.
    control = tmp_path / "control-marker"
    _crafted_sb3_zip(model, tmp_path / "control.zip", control)
    with contextlib.suppress(Exception):
        PPO.load(tmp_path / "control.zip", device="cpu")
    assert control.exists()

    marker = tmp_path / "marker"
    _crafted_sb3_zip(model, folder / "policy.zip", marker)
    only_zip = tmp_path / "only-zip"
    only_zip.mkdir()
    (only_zip / "policy.zip").write_bytes((folder / "policy.zip").read_bytes())
    venvs = [make_venv(LUNAR, cfg)[0] for _ in range(2)]
    _opened = opened = []
    try:
        loaded = load_policy(folder, venvs[0])
        with pytest.raises(DataError, match=f"{re.escape(str(only_zip / SPEC_FILE))}: file not"):
            load_policy(only_zip, venvs[1])
    finally:
        _opened = None
    assert not marker.exists()
    assert not [p for p in opened if p.endswith(".zip")]
    assert {Path(p).name for p in opened if Path(p).parent == folder} == {
        SPEC_FILE,
        WEIGHTS_FILE,
        OPTIMIZER_FILE,
    }
    np.testing.assert_array_equal(
        loaded.predict(_obs(), deterministic=True)[0], model.predict(_obs(), deterministic=True)[0]
    )


# --- malformed folders ------------------------------------------------------------------------


def _edit_spec(edit: Callable[[dict[str, Any]], None]) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        spec = json.loads((folder / SPEC_FILE).read_text())
        edit(spec)
        (folder / SPEC_FILE).write_text(json.dumps(spec))

    return apply


def _edit_tensors(name: str, edit: Callable[[dict[str, Any]], None]) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        state = torch.load(folder / name, weights_only=True)
        edit(state)
        torch.save(state, folder / name)

    return apply


def _set(d: dict[str, Any], dotted: str, value: Any) -> None:
    *path, last = dotted.split(".")
    for key in path:
        d = d[key]
    d[last] = value


def _nan_at(state: dict[str, Any], key: str) -> None:
    state[key].view(-1)[0] = float("nan")


MALFORMED: dict[str, tuple[Callable[[Path], None], str]] = {
    "bad json": (
        lambda f: (f / SPEC_FILE).write_text('{"format": "prefpipe.ppo_policy",'),
        rf"{SPEC_FILE}: not valid JSON",
    ),
    "NaN in json": (
        lambda f: (f / SPEC_FILE).write_text(
            (f / SPEC_FILE).read_text().replace('"learning_rate": 0.0003', '"learning_rate": NaN')
        ),
        rf"{SPEC_FILE}: not valid JSON \(NaN is not a JSON number",
    ),
    "missing key": (
        _edit_spec(lambda s: s["hyperparameters"].pop("n_steps")),
        rf"{SPEC_FILE}: missing field 'hyperparameters.n_steps'",
    ),
    "wrong type": (
        _edit_spec(lambda s: _set(s, "hyperparameters.batch_size", "16")),
        rf"{SPEC_FILE}: field 'hyperparameters.batch_size' must be int",
    ),
    "out of range": (
        _edit_spec(lambda s: _set(s, "hyperparameters.gamma", 1.5)),
        rf"{SPEC_FILE}: field 'hyperparameters.gamma' is 1.5, must be in \(0, 1\]",
    ),
    "wrong observation shape": (
        _edit_spec(lambda s: _set(s, "observation_space.shape", [9])),
        rf"{SPEC_FILE}: field 'observation_space.shape' is \[9\], the env's observation_space",
    ),
    "wrong action bounds": (
        _edit_spec(lambda s: _set(s, "action_space.high", [2.0, 1.0])),
        rf"{SPEC_FILE}: field 'action_space.high' is \[2.0, 1.0\]",
    ),
    "wrong net_arch": (
        _edit_spec(lambda s: _set(s, "policy_kwargs.net_arch", [32])),
        rf"{WEIGHTS_FILE}: tensor 'mlp_extractor.policy_net.0.weight' is \(16, 8\), the policy"
        r" needs \(32, 8\)",
    ),
    "unknown activation": (
        _edit_spec(lambda s: _set(s, "policy_kwargs.activation_fn", "os.system")),
        rf"{SPEC_FILE}: field 'policy_kwargs.activation_fn' is 'os.system', must be one of",
    ),
    "missing weights file": (
        lambda f: (f / WEIGHTS_FILE).unlink(),
        rf"{WEIGHTS_FILE}: file not found",
    ),
    "wrong weight shape": (
        _edit_tensors(WEIGHTS_FILE, lambda s: s.update({"action_net.bias": torch.zeros(3)})),
        rf"{WEIGHTS_FILE}: tensor 'action_net.bias' is \(3,\), the policy needs \(2,\)",
    ),
    "NaN weight": (
        _edit_tensors(WEIGHTS_FILE, lambda s: _nan_at(s, "value_net.weight")),
        rf"{WEIGHTS_FILE}: tensor 'value_net.weight' has non-finite values",
    ),
    "not a tensor file": (
        lambda f: (f / WEIGHTS_FILE).write_bytes(b"not a torch file"),
        rf"{WEIGHTS_FILE}: not a tensor file torch loads with weights_only=True",
    ),
    "NaN optimizer moment": (
        _edit_tensors(OPTIMIZER_FILE, lambda s: _nan_at(s["state"][0], "exp_avg")),
        rf"{OPTIMIZER_FILE}: tensor 'state\[0\].exp_avg' has non-finite values",
    ),
    "optimizer of another net": (
        _edit_tensors(OPTIMIZER_FILE, lambda s: s["param_groups"][0]["params"].pop()),
        rf"{OPTIMIZER_FILE}: field 'param_groups\[0\].params' is",
    ),
    "vecnormalize claimed but absent": (
        _edit_spec(lambda s: _set(s, "vecnormalize", True)),
        rf"{SPEC_FILE}: field 'vecnormalize' says the policy acts on normalized observations",
    ),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_a_malformed_folder_is_one_data_error_naming_file_and_field(
    case: str, saved, cfg: TaskConfig
) -> None:
    corrupt, message = MALFORMED[case]
    _, folder = saved
    corrupt(folder)
    with pytest.raises(DataError, match=rf"^{re.escape(str(folder))}/{message}"):
        load_policy(folder, make_venv(LUNAR, cfg)[0])


def test_bad_vecnormalize_statistics_are_a_data_error(cfg: TaskConfig, tmp_path: Path) -> None:
    cfg = cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"normalize_obs": True})})
    model, venv = _trained(cfg)
    save_policy(model, venv, tmp_path / "p")
    stats = tmp_path / "p" / VECNORMALIZE_FILE
    with np.load(stats) as z:
        arrays = dict(z)
    np.savez(stats, **{**arrays, "var": np.full(8, np.inf)})
    with pytest.raises(DataError, match=rf"{re.escape(str(stats))}: array 'var' must be finite"):
        load_policy(tmp_path / "p", make_venv(LUNAR, cfg)[0])
    stats.unlink()
    with pytest.raises(DataError, match=rf"{re.escape(str(stats))}: file not found"):
        load_policy(tmp_path / "p", make_venv(LUNAR, cfg)[0])


# --- export ----------------------------------------------------------------------------------


def test_export_gives_a_zip_ppo_load_reads_with_equal_actions(saved, tmp_path, cfg) -> None:
    model, folder = saved
    export_sb3_zip(folder, make_venv(LUNAR, cfg)[0], tmp_path / "out.zip")
    first = (tmp_path / "out.zip").read_bytes()
    export_sb3_zip(folder, make_venv(LUNAR, cfg)[0], tmp_path / "out.zip")
    assert (tmp_path / "out.zip").read_bytes() == first  # deterministic, like the folder
    loaded = PPO.load(tmp_path / "out.zip", env=make_venv(LUNAR, cfg)[0], device="cpu")
    obs = _obs()
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    assert loaded.num_timesteps == model.num_timesteps
    assert loaded.n_steps == model.n_steps


# --- the online query loop ------------------------------------------------------------------


class _Learner:
    """Records what train_with_preferences asks of a learner."""

    def __init__(self) -> None:
        self.asked: list[tuple[Rollouts, int]] = []
        self.config = type("C", (), {"refit_epochs": 1})()

    @property
    def n_queries(self) -> int:
        return sum(n for _, n in self.asked)

    def query(self, rollouts: Rollouts, n: int, rng: np.random.Generator) -> None:
        self.asked.append((rollouts, n))

    def fit(self, rng: np.random.Generator, epochs: int, normalize: bool, step: int) -> Any:
        return type("R", (), {"val_accuracy": 0.5})()


def test_each_update_cuts_its_queries_from_the_latest_training_episodes(
    cfg: TaskConfig, smoke_params: Params
) -> None:
    venv, rec = make_venv(LUNAR, cfg)
    model = make_ppo(venv, cfg.ppo, 0)
    seed_envs(venv, 0)
    online = smoke_params.sweep.online.model_copy(
        update={
            "enabled": True,
            "queries_per_update": 10,
            "update_every_steps": 512,
            "max_queries": 25,
        }
    )
    learner = _Learner()
    rng = np.random.default_rng(0)
    train_with_preferences(model, rec, 4 * 512, learner, online, rng, lambda _: None)  # type: ignore[arg-type]
    # 10 per update up to max_queries: the last update takes what is left, then none are cut
    assert [n for _, n in learner.asked] == [10, 10, 5]
    assert all(r.n_episodes > 0 for r, _ in learner.asked)  # the recorder's finished episodes
    fresh = np.random.default_rng(0).bit_generator.state
    assert rng.bit_generator.state == fresh  # the loop itself draws nothing: the learner does
