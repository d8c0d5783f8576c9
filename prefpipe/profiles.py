"""Profiles: overlays on ``params.yaml``, the base (which is the default profile).

``profiles/<name>.yaml`` holds only the keys in which a profile differs from the base.
:func:`compose` lays it over the base; :func:`write_profile_params` writes the full params file
of a profile (the tests do, in temporary copies of the repo); :func:`exp_set_params` turns it
into ``dvc exp run -S`` overrides. A profile's ``scratch.tasks`` names the tasks it would run
from scratch; composed, it keeps those of them that ``tasks`` lists (:func:`overlay_for`), so a
profile runs with any ``tasks``. ``make repro PROFILE=<name>`` runs ``python -m
prefpipe.profiles <name>``: the profile as a DVC experiment of that name in a temporary
workspace, so no tracked file is rewritten and ``dvc exp show`` compares profiles side by side.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from prefpipe.config import Params, ParamsError, params_from_dict
from prefpipe.tasks import available_tasks
from prefpipe.validation import read_yaml_mapping


def compose(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``overlay`` laid over it: mappings merge key by key, recursively; lists and
    scalars in the overlay replace the base's value. Neither argument is modified."""
    out = dict(base)
    for key, value in overlay.items():
        old = out.get(key)
        out[key] = (
            compose(old, value)
            if isinstance(old, Mapping) and isinstance(value, Mapping)
            else value
        )
    return out


def overlay_for(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    """``overlay``, where it sets ``tasks`` or ``scratch.tasks``, with the composed
    ``scratch.tasks`` cut to the composed ``tasks``, as params require: a profile's from-scratch
    runs go to those of its tasks that are run. A name that is no task at all is kept, for
    params to refuse."""
    scratch = overlay.get("scratch")
    sets_scratch = isinstance(scratch, Mapping) and "tasks" in scratch
    if not (sets_scratch or "tasks" in overlay):
        return dict(overlay)
    data = compose(base, overlay)
    tasks, names = data.get("tasks"), (data.get("scratch") or {}).get("tasks")
    if not isinstance(tasks, list) or not isinstance(names, list):
        return dict(overlay)  # params say what is wrong
    known = available_tasks()
    kept = [t for t in names if t in tasks or t not in known]
    if kept == names:
        return dict(overlay)
    return {
        **overlay,
        "scratch": {**(scratch if isinstance(scratch, Mapping) else {}), "tasks": kept},
    }


def _read_mapping(path: Path, *, empty_ok: bool = False) -> dict[str, Any]:
    if empty_ok:
        try:
            if yaml.safe_load(path.read_text()) is None:
                return {}  # a profile with no differences (the default one)
        except (OSError, yaml.YAMLError):
            pass  # read_yaml_mapping says what is wrong, in one line
    return read_yaml_mapping(path)


def profile_params(base_path: Path | str, profile_path: Path | str) -> dict[str, Any]:
    """The full params of a profile (its overlay composed over the base), validated.

    Raises:
        ParamsError: naming the profile file, the dotted key and the bad value.
    """
    base = _read_mapping(Path(base_path))
    data = compose(base, overlay_for(base, _read_mapping(Path(profile_path), empty_ok=True)))
    params_from_dict(data, f"{profile_path} (over {base_path})")
    return data


def write_profile_params(
    base_path: Path | str, profile_path: Path | str, out_path: Path | str
) -> Params:
    """Writes the full params file of a profile to ``out_path`` and returns it validated.

    ``out_path`` may be ``base_path`` itself (the base is read first): meant for temporary copies
    of the repo. Users run a profile with ``make repro PROFILE=<name>``, which rewrites nothing.
    """
    data = profile_params(base_path, profile_path)
    Path(out_path).write_text(yaml.safe_dump(data, sort_keys=False, width=100))
    return params_from_dict(data, str(out_path))


# --- DVC experiments -----------------------------------------------------------------------


def _hydra_key(key: object) -> str:
    if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", key):
        raise ParamsError(f"{key!r}: only keys of letters, digits, _ and - can be overridden")
    return key


def _hydra_escape(text: str) -> str:
    """Text for a quoted Hydra string. A backslash escapes only what follows it there: a quote,
    the closing quote, or (for OmegaConf) a ``${`` interpolation, which stays literal text."""
    text = re.sub(r"(\\*)'", lambda m: m[1] * 2 + "\\'", text)
    text = re.sub(r"(\\*)\$\{", lambda m: m[1] * 2 + "\\${", text)
    return re.sub(r"(\\*)\Z", lambda m: m[1] * 2, text)


def _hydra_value(value: Any) -> str:
    """``value`` in Hydra's override grammar, which ``dvc exp run -S`` parses."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ParamsError(f"{value!r}: not a finite number")
        return repr(value)
    if isinstance(value, str):  # quoted, so spaces, commas and colons stay text
        return "'" + _hydra_escape(value) + "'"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_hydra_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        items = (f"{_hydra_key(k)}: {_hydra_value(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    raise ParamsError(f"{value!r}: a {type(value).__name__} has no Hydra override form")


def _overrides(base: Mapping[str, Any], overlay: Mapping[str, Any], prefix: str) -> list[str]:
    """The overlay's leaves as ``++dotted.key=value`` (``++`` adds or replaces the key)."""
    out = []
    for key, value in overlay.items():
        path = f"{prefix}{_hydra_key(key)}"
        old = base.get(key)
        if isinstance(old, Mapping) and isinstance(value, Mapping):
            out += _overrides(old, value, f"{path}.")
        else:  # what compose() replaces whole
            out.append(f"++{path}={_hydra_value(value)}")
    return out


def exp_set_params(base_path: Path | str, profile_path: Path | str) -> list[str]:
    """``-S`` arguments for ``dvc exp run`` that turn ``base_path`` into the profile's params.

    The composed params are validated first, so a bad profile fails before DVC starts.
    """
    profile_params(base_path, profile_path)
    base = _read_mapping(Path(base_path))
    overlay = overlay_for(base, _read_mapping(Path(profile_path), empty_ok=True))
    return [arg for o in _overrides(base, overlay, "") for arg in ("-S", o)]


def run_profile(name: str, root: Path = Path()) -> int:
    """``dvc exp run`` of profile ``name`` in a temporary workspace, as experiment ``name``.

    A previous experiment of that name on the same commit is replaced; its outputs stay in the
    DVC cache, so unchanged stages are restored, not rerun. Returns DVC's exit status.
    """
    args = exp_set_params(root / "params.yaml", root / "profiles" / f"{name}.yaml")
    listed = subprocess.run(
        ["dvc", "exp", "list", "--name-only"], cwd=root, capture_output=True, text=True
    )
    if name in listed.stdout.split():
        subprocess.run(["dvc", "exp", "remove", name], cwd=root, check=True)
    # Stage commands import prefpipe from the experiment's own copy, not the editable install.
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join(filter(None, [".", os.environ.get("PYTHONPATH")]))
    )
    cmd = ["dvc", "exp", "run", "--temp", "-n", name, *args]
    return subprocess.run(cmd, cwd=root, env=env).returncode


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m prefpipe.profiles <profile name>")
    try:
        sys.exit(run_profile(sys.argv[1]))
    except ParamsError as err:
        sys.exit(f"error: {err}")
