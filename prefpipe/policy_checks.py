"""Readers and checks for the plain files of a policy folder (:mod:`prefpipe.policy_io`).

Each raises one :class:`prefpipe.data.DataError` naming the file and the field.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from prefpipe.data import DataError


def read_json(path: Path) -> dict[str, Any]:
    def no_constants(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    try:
        obj = json.loads(path.read_text(), parse_constant=no_constants)
    except FileNotFoundError:
        raise DataError(
            f"{path}: file not found (a policy is a prefpipe policy folder; SB3 zips are never"
            " loaded)"
        ) from None
    except OSError as err:
        raise DataError(f"{path}: cannot be read ({err})") from None
    except (ValueError, UnicodeDecodeError) as err:
        raise DataError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(obj, dict):
        raise DataError(f"{path}: must hold a JSON object")
    return obj


def read_tensors(path: Path) -> Any:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except OSError as err:
        raise DataError(f"{path}: cannot be read ({err})") from None
    try:
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a damaged or non-tensor file
        raise DataError(
            f"{path}: not a tensor file torch loads with weights_only=True"
            f" ({type(err).__name__}: {err})"
        ) from None


def check_tensors(path: Path, got: Any, want: dict[str, Any]) -> None:
    """``got`` must have exactly ``want``'s keys, each a finite tensor of the wanted shape (and
    dtype, where ``want`` holds tensors)."""
    if not isinstance(got, dict):
        raise DataError(f"{path}: must hold a dict of tensors, not {type(got).__name__}")
    missing, extra = set(want) - set(got), set(got) - set(want)
    if missing or extra:
        raise DataError(
            f"{path}: missing tensors {sorted(missing)},"
            f" unexpected tensors {sorted(map(str, extra))}"
        )
    for key, ref in want.items():
        t = got[key]
        shape = ref.shape if isinstance(ref, torch.Tensor) else ref
        if not isinstance(t, torch.Tensor) or t.shape != shape:
            have = tuple(t.shape) if isinstance(t, torch.Tensor) else type(t).__name__
            raise DataError(f"{path}: tensor '{key}' is {have}, the policy needs {tuple(shape)}")
        if isinstance(ref, torch.Tensor) and t.dtype != ref.dtype:
            raise DataError(f"{path}: tensor '{key}' is {t.dtype}, the policy needs {ref.dtype}")
        if not torch.isfinite(t).all():
            raise DataError(f"{path}: tensor '{key}' has non-finite values")


def _is(value: Any, kind: type | tuple[type, ...]) -> bool:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(value, bool):
        return bool in kinds
    if isinstance(value, int) and float in kinds:
        return True  # 1 for 1.0, as people write by hand
    return isinstance(value, kinds)


def field(path: Path, obj: dict[str, Any], key: str, kind: Any, where: str = "") -> Any:
    if key not in obj:
        raise DataError(f"{path}: missing field '{where}{key}'")
    value = obj[key]
    if not _is(value, kind):
        names = "/".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise DataError(f"{path}: field '{where}{key}' must be {names}, not {value!r}")
    return value


def require(path: Path, name: str, value: Any, ok: Any, need: str = "") -> None:
    if not ok:
        raise DataError(
            f"{path}: field '{name}' is {value!r}" + (f", must be {need}" if need else "")
        )


def check_net_arch(path: Path, net_arch: Any) -> None:
    def sizes_ok(v: Any) -> bool:
        return isinstance(v, list) and all(_is(n, int) and n >= 1 for n in v)

    ok = sizes_ok(net_arch) or (
        isinstance(net_arch, dict)
        and set(net_arch) == {"pi", "vf"}
        and all(sizes_ok(v) for v in net_arch.values())
    )
    require(path, "policy_kwargs.net_arch", net_arch, ok, "sizes >= 1, or {pi: [...], vf: [...]}")


def check_space(path: Path, key: str, saved: dict[str, Any], space: spaces.Space[Any]) -> None:
    def mismatch(name: str, value: Any, env_value: Any) -> DataError:
        return DataError(
            f"{path}: field '{key}.{name}' is {value!r}, the env's {key} has {env_value!r}"
        )

    kind = field(path, saved, "type", str, where=f"{key}.")
    if kind != "Box" or not isinstance(space, spaces.Box):
        raise mismatch("type", kind, type(space).__name__)
    shape = field(path, saved, "shape", list, where=f"{key}.")
    if shape != list(space.shape):
        raise mismatch("shape", shape, list(space.shape))
    dtype = field(path, saved, "dtype", str, where=f"{key}.")
    if dtype != str(space.dtype):
        raise mismatch("dtype", dtype, str(space.dtype))
    for bound in ("low", "high"):
        values = field(path, saved, bound, list, where=f"{key}.")
        env_bound = getattr(space, bound)
        if not all(_is(v, float) or v in ("inf", "-inf") for v in values):
            raise DataError(f"{path}: field '{key}.{bound}' must be numbers or 'inf'/'-inf'")
        arr = np.array([float(v) for v in values], np.float64)
        if arr.shape != (env_bound.size,) or not np.array_equal(arr, env_bound.ravel()):
            raise mismatch(bound, values, encode_bounds(env_bound))


def encode_bounds(a: np.ndarray) -> list[float | str]:
    """JSON has no infinity: +-inf become the strings "inf" / "-inf"."""
    return [x if math.isfinite(x) else ("inf" if x > 0 else "-inf") for x in a.ravel().tolist()]


def check_optimizer_state(path: Path, saved: Any, optimizer: torch.optim.Optimizer) -> None:
    """``saved`` must be ``optimizer``'s state dict: the same groups and hyperparameters, and
    Adam's finite moments shaped like the parameters."""
    fresh = optimizer.state_dict()
    if not isinstance(saved, dict) or set(saved) != {"state", "param_groups"}:
        raise DataError(f"{path}: not an optimizer state (keys 'state' and 'param_groups')")
    groups = saved["param_groups"]
    if not isinstance(groups, list) or len(groups) != len(fresh["param_groups"]):
        raise DataError(f"{path}: field 'param_groups' must be {len(fresh['param_groups'])} groups")
    for i, (got, want) in enumerate(zip(groups, fresh["param_groups"], strict=True)):
        for key, value in want.items():
            if not isinstance(got, dict) or got.get(key) != value:
                have = got.get(key) if isinstance(got, dict) else got
                raise DataError(
                    f"{path}: field 'param_groups[{i}].{key}' is {have!r}, the policy's"
                    f" optimizer has {value!r}"
                )
    params = {
        idx: p
        for group, want in zip(optimizer.param_groups, fresh["param_groups"], strict=True)
        for idx, p in zip(want["params"], group["params"], strict=True)
    }
    state = saved["state"]
    if not isinstance(state, dict):
        raise DataError(f"{path}: field 'state' must be a dict")
    for idx, entry in state.items():
        where = f"state[{idx!r}]"
        if idx not in params or not isinstance(entry, dict):
            raise DataError(f"{path}: field '{where}' is not the state of a policy parameter")
        if set(entry) != {"step", "exp_avg", "exp_avg_sq"}:
            raise DataError(f"{path}: field '{where}' must hold step, exp_avg and exp_avg_sq")
        p = params[idx].detach()
        wanted = {f"{where}.step": torch.Size([]), f"{where}.exp_avg": p, f"{where}.exp_avg_sq": p}
        check_tensors(path, {f"{where}.{k}": v for k, v in entry.items()}, wanted)


def read_obs_stats(path: Path, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
    """VecNormalize's observation mean, var and count, checked against ``shape``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in ("mean", "var", "count")}
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except KeyError as err:
        raise DataError(f"{path}: missing array {err}") from None
    except (ValueError, OSError, zipfile.BadZipFile) as err:
        raise DataError(f"{path}: not a readable npz ({err})") from None
    for key, want in (("mean", shape), ("var", shape), ("count", ())):
        a = arrays[key]
        if a.shape != want or a.dtype.kind != "f" or not np.isfinite(a).all():
            raise DataError(f"{path}: array '{key}' must be finite floats of shape {want}")
    if (arrays["var"] < 0).any() or arrays["count"] <= 0:
        raise DataError(f"{path}: array 'var' must be >= 0 and 'count' > 0")
    return arrays
