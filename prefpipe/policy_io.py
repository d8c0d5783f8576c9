"""PPO policies on disk as plain data: a folder that loads without running code from it.

SB3's ``PPO.load`` cloudpickle-loads eight ``:serialized:`` entries of its zip (policy class,
spaces, schedules, the last observation), so a zip from a tampered DVC remote or cluster worker
runs its own code in whichever stage loads it. A prefpipe policy folder holds only data:

- ``policy.json``: what rebuilds the PPO object as :func:`prefpipe.training.make_ppo` does
  (policy kwargs, spaces, hyperparameters, step counters, seed, format version);
- ``policy_weights.pt``: the policy's state dict;
- ``policy_optimizer.pt``: Adam's moments and step counts. SB3's load restores them and the
  sweep continues training pi_beta, so they are kept: continued training steps exactly as
  after ``PPO.load``;
- ``policy_vecnormalize.npz``: observation statistics, when the env is normalized.

The ``.pt`` files are read with ``torch.load(weights_only=True)``, whose unpickler builds only
tensors and plain containers (no imports, no calls), then checked key by key against the model
the JSON describes; the npz with ``allow_pickle=False``. Other files in the folder (an old SB3
zip, say) are never opened. The file names are prefixed so the folder can be a stage's whole
output next to its other files. The same model gives the same bytes (DVC hashes): JSON with
sorted keys, tensors saved through memory, npz with fixed timestamps. :func:`export_sb3_zip`
writes a normal SB3 zip for people who want ``PPO.load``.
"""

from __future__ import annotations

import io
import re
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule
from stable_baselines3.common.vec_env import (
    VecEnv,
    VecNormalize,
    unwrap_vec_normalize,
    unwrap_vec_wrapper,
)
from torch import nn

from prefpipe.data import DataError
from prefpipe.io import atomic_path, save_npz, write_json
from prefpipe.policy_checks import (
    check_net_arch,
    check_optimizer_state,
    check_space,
    check_tensors,
    encode_bounds,
    field,
    read_json,
    read_obs_stats,
    read_tensors,
    require,
)
from prefpipe.training import RelabelingPPO
from prefpipe.wrappers import RecordingVecEnv

FORMAT = "prefpipe.ppo_policy"
VERSION = 1
SPEC_FILE = "policy.json"
WEIGHTS_FILE = "policy_weights.pt"
OPTIMIZER_FILE = "policy_optimizer.pt"
VECNORMALIZE_FILE = "policy_vecnormalize.npz"

_ACTIVATIONS: dict[str, type[nn.Module]] = {
    c.__name__: c for c in (nn.Tanh, nn.ReLU, nn.ELU, nn.LeakyReLU, nn.GELU, nn.SiLU)
}
_POLICY_KWARGS = {"net_arch", "activation_fn", "ortho_init"}
_Check = tuple[type, Callable[[Any], bool], str]
_HYPER: dict[str, _Check] = {
    "n_steps": (int, lambda v: v >= 1, ">= 1"),
    "batch_size": (int, lambda v: v >= 1, ">= 1"),
    "n_epochs": (int, lambda v: v >= 1, ">= 1"),
    "learning_rate": (float, lambda v: v > 0, "> 0"),
    "gamma": (float, lambda v: 0 < v <= 1, "in (0, 1]"),
    "gae_lambda": (float, lambda v: 0 < v <= 1, "in (0, 1]"),
    "ent_coef": (float, lambda v: v >= 0, ">= 0"),
    "vf_coef": (float, lambda v: v >= 0, ">= 0"),
    "clip_range": (float, lambda v: v > 0, "> 0"),
    "max_grad_norm": (float, lambda v: v > 0, "> 0"),
    "normalize_advantage": (bool, lambda v: True, "true or false"),
}
_COUNTERS = ("num_timesteps", "n_updates", "episode_num")
"""Counters SB3's load restores: steps so far (``reset_num_timesteps=False`` continues from it),
updates and episodes (logging)."""


# --- save ---------------------------------------------------------------------------------


def save_policy(model: PPO, venv: VecEnv, out_dir: Path) -> None:
    """Writes ``model`` (and ``venv``'s VecNormalize statistics) into the folder ``out_dir``.

    The folder may hold other files (a stage's reward model); this format's files are replaced.
    """
    spec = _spec(model, venv)
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_tensors(out_dir / WEIGHTS_FILE, model.policy.state_dict())
    _write_tensors(out_dir / OPTIMIZER_FILE, model.policy.optimizer.state_dict())
    norm = unwrap_vec_normalize(venv)
    stats = out_dir / VECNORMALIZE_FILE
    if norm is not None:
        rms = _obs_rms(norm)
        save_npz(stats, mean=rms.mean, var=rms.var, count=np.asarray(rms.count))
    else:
        stats.unlink(missing_ok=True)
    write_json(spec, out_dir / SPEC_FILE)


def _spec(model: PPO, venv: VecEnv) -> dict[str, Any]:
    policy = model.policy
    if type(policy) is not ActorCriticPolicy or model.use_sde or model.clip_range_vf is not None:
        raise ValueError("prefpipe saves MlpPolicy PPO without gSDE or value clipping only")
    extra = set(model.policy_kwargs) - _POLICY_KWARGS
    if extra:
        raise ValueError(f"policy_kwargs {sorted(extra)} cannot be saved (only {_POLICY_KWARGS})")
    act = policy.activation_fn.__name__
    if _ACTIVATIONS.get(act) is not policy.activation_fn:
        raise ValueError(f"activation {act} cannot be saved (only {sorted(_ACTIVATIONS)})")
    hyper = {name: getattr(model, name) for name in _HYPER}
    hyper["clip_range"] = _constant(model.clip_range, "clip_range")
    if not isinstance(model.learning_rate, float | int):
        raise ValueError("prefpipe saves a constant learning rate only")
    return {
        "format": FORMAT,
        "version": VERSION,
        "policy_kwargs": {
            "net_arch": policy.net_arch,
            "activation_fn": act,
            "ortho_init": policy.ortho_init,
        },
        "observation_space": _space_spec(model.observation_space),
        "action_space": _space_spec(model.action_space),
        "hyperparameters": {**hyper, "target_kl": model.target_kl},
        "seed": model.seed,
        "counters": {
            "num_timesteps": model.num_timesteps,
            "n_updates": model._n_updates,
            "episode_num": model._episode_num,
        },
        "vecnormalize": unwrap_vec_normalize(venv) is not None,
    }


def _constant(schedule: Any, name: str) -> float:
    inner = schedule.value_schedule if isinstance(schedule, FloatSchedule) else schedule
    if not isinstance(inner, ConstantSchedule):
        raise ValueError(f"prefpipe saves a constant {name} only, not {schedule}")
    return float(inner.val)


def _space_spec(space: spaces.Space[Any]) -> dict[str, Any]:
    if not isinstance(space, spaces.Box):
        raise ValueError(f"prefpipe saves policies on Box spaces only, not {space}")
    return {
        "type": "Box",
        "shape": list(space.shape),
        "dtype": str(space.dtype),
        "low": encode_bounds(space.low),
        "high": encode_bounds(space.high),
    }


def _write_tensors(path: Path, obj: Any) -> None:
    buf = io.BytesIO()  # through memory: torch names the archive's root folder after the file
    torch.save(obj, buf)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue())


def _obs_rms(norm: VecNormalize) -> RunningMeanStd:
    rms = norm.obs_rms
    if not isinstance(rms, RunningMeanStd):
        raise TypeError("prefpipe supports VecNormalize on Box observations only")
    return rms


# --- load ---------------------------------------------------------------------------------


def load_policy(policy_dir: Path, venv: VecEnv, training: bool = True) -> RelabelingPPO:
    """Rebuilds the PPO saved in ``policy_dir`` on ``venv``, as SB3's load would, from plain data.

    Like SB3's load, the model is seeded with its saved seed (torch, numpy, the envs) and starts
    from a fresh reset; Adam's state and the step counters continue where they were.

    Args:
        training: False freezes VecNormalize's statistics (evaluation, rollout sampling).

    Raises:
        DataError: naming the file and field, for anything missing or malformed.
    """
    spec_path = policy_dir / SPEC_FILE
    spec = read_json(spec_path)
    _check_format(spec_path, spec)
    for key in ("observation_space", "action_space"):
        check_space(spec_path, key, field(spec_path, spec, key, dict), getattr(venv, key))
    model = _build(spec_path, spec, venv)
    counters = field(spec_path, spec, "counters", dict)
    for key in _COUNTERS:
        value = field(spec_path, counters, key, int, where="counters.")
        require(spec_path, f"counters.{key}", value, value >= 0, ">= 0")
    model.num_timesteps = counters["num_timesteps"]
    model._n_updates = counters["n_updates"]
    model._episode_num = counters["episode_num"]

    weights = read_tensors(policy_dir / WEIGHTS_FILE)
    check_tensors(policy_dir / WEIGHTS_FILE, weights, model.policy.state_dict())
    model.policy.load_state_dict(weights)
    optimizer_state = read_tensors(policy_dir / OPTIMIZER_FILE)
    check_optimizer_state(policy_dir / OPTIMIZER_FILE, optimizer_state, model.policy.optimizer)
    model.policy.optimizer.load_state_dict(optimizer_state)

    norm = unwrap_vec_normalize(venv)
    saved_norm = field(spec_path, spec, "vecnormalize", bool)
    if saved_norm != (norm is not None):
        trained = "normalized" if saved_norm else "raw"
        raise DataError(
            f"{spec_path}: field 'vecnormalize' says the policy acts on {trained} observations,"
            f" but the env {'has' if norm is not None else 'has no'} VecNormalize"
        )
    if norm is not None:
        rms = _obs_rms(norm)
        stats = read_obs_stats(policy_dir / VECNORMALIZE_FILE, rms.mean.shape)
        rms.mean, rms.var, rms.count = stats["mean"], stats["var"], float(stats["count"])
        norm.training = training
    rec = unwrap_vec_wrapper(venv, RecordingVecEnv)
    if rec is not None:  # the saved n_steps decides the rollout length, not the config's
        rec.keep_steps = max(rec.keep_steps, model.n_steps)
    return model


def _build(spec_path: Path, spec: dict[str, Any], venv: VecEnv) -> RelabelingPPO:
    kw = field(spec_path, spec, "policy_kwargs", dict)
    net_arch = field(spec_path, kw, "net_arch", (list, dict), where="policy_kwargs.")
    check_net_arch(spec_path, net_arch)
    act_name = field(spec_path, kw, "activation_fn", str, where="policy_kwargs.")
    activation = _ACTIVATIONS.get(act_name)
    need = f"one of {sorted(_ACTIVATIONS)}"
    require(spec_path, "policy_kwargs.activation_fn", act_name, activation, need)
    # Only what differs from SB3's defaults, so an export's policy_kwargs look like make_ppo's.
    policy_kwargs: dict[str, Any] = {"net_arch": net_arch}
    if activation is not nn.Tanh:
        policy_kwargs["activation_fn"] = activation
    if not field(spec_path, kw, "ortho_init", bool, where="policy_kwargs."):
        policy_kwargs["ortho_init"] = False
    hp = field(spec_path, spec, "hyperparameters", dict)
    hyper: dict[str, Any] = {}
    for name, (kind, ok, need) in _HYPER.items():
        hyper[name] = field(spec_path, hp, name, kind, where="hyperparameters.")
        require(spec_path, f"hyperparameters.{name}", hyper[name], ok(hyper[name]), need)
    target_kl = field(spec_path, hp, "target_kl", (float, type(None)), where="hyperparameters.")
    ok_kl = target_kl is None or target_kl > 0
    require(spec_path, "hyperparameters.target_kl", target_kl, ok_kl, "null or > 0")
    seed = field(spec_path, spec, "seed", (int, type(None)))
    try:
        return RelabelingPPO(
            "MlpPolicy",
            venv,
            **hyper,
            target_kl=target_kl,
            policy_kwargs=policy_kwargs,
            seed=seed,
            device="cpu",
            verbose=0,
        )
    except (AssertionError, ValueError) as err:  # SB3 checks a few combinations itself
        raise DataError(f"{spec_path}: hyperparameters SB3 refuses ({err})") from None


def _check_format(path: Path, spec: dict[str, Any]) -> None:
    fmt = field(path, spec, "format", str)
    require(path, "format", fmt, fmt == FORMAT, repr(FORMAT))
    version = field(path, spec, "version", int)
    require(path, "version", version, version == VERSION, f"{VERSION} (this prefpipe's)")


# --- export -------------------------------------------------------------------------------


def export_sb3_zip(policy_dir: Path, venv: VecEnv, zip_path: Path) -> None:
    """Writes the policy in ``policy_dir`` as a normal SB3 zip, for ``PPO.load``.

    With VecNormalize, its statistics also go to ``<zip stem>.vecnormalize.pkl`` in SB3's own
    format (``VecNormalize.load``). Both are pickle-based: for people, never for the pipeline.
    """
    model = load_policy(policy_dir, venv, training=False)
    with atomic_path(zip_path) as tmp:
        raw = tmp.with_name(tmp.name + ".raw.zip")
        model.save(raw)
        _strip_zip_times(raw, tmp)
    norm = unwrap_vec_normalize(venv)
    if norm is not None:
        with atomic_path(zip_path.with_name(zip_path.stem + ".vecnormalize.pkl")) as tmp:
            norm.save(str(tmp))


def _strip_zip_times(src: Path, dst: Path) -> None:
    """Copies an SB3 zip so that the same model gives the same bytes, then removes ``src``.

    Every entry's timestamp is set to 1980-01-01, and the memory addresses in the
    human-readable reprs SB3 writes next to each serialized class (``<function f at 0x7f..>``;
    loading uses the serialized copy, not these) are blanked.
    """
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            fixed = zipfile.ZipInfo(info.filename, date_time=(1980, 1, 1, 0, 0, 0))
            fixed.compress_type = zipfile.ZIP_DEFLATED
            content = zin.read(info.filename)
            if info.filename == "data":
                content = re.sub(rb" at 0x[0-9a-f]+", b"", content)
            zout.writestr(fixed, content)
    src.unlink()
