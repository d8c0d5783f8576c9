"""Validation machinery for :mod:`prefpipe.config`: strict frozen pydantic sections whose every
failure is one :class:`ParamsError` line, ``<dotted.key> = <value>: <why>``."""

from __future__ import annotations

import re
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError


class ParamsError(ValueError):
    """A params file holds a missing, unknown, mistyped or out-of-range value."""


# --- Field types and checks ----------------------------------------------------------------

NO_VALUE = object()


def check(cond: bool, key: str, value: object, why: str) -> None:
    """Fails at ``<loc>.<key>`` (``key`` may be empty: the field at ``loc`` itself)."""
    if not cond:
        raise PydanticCustomError("params", "{why}", {"why": why, "key": key, "value": value})


def rule(ok: Callable[[Any], bool], why: str) -> AfterValidator:
    """A range check on one field; the error names the field and quotes its value."""

    def validate(value: Any) -> Any:
        check(ok(value), "", value, why)
        return value

    return AfterValidator(validate)


def _yaml_float(value: Any) -> Any:
    """YAML 1.1 (PyYAML) reads ``3e-4`` or ``1e-05`` as a string: accept it as the number."""
    try:
        return float(value) if isinstance(value, str) else value
    except ValueError:
        return value


def omega_part(value: Any) -> Any:
    why = f"write it as {value}.0 (DVC names the sweep's paths after the number as written)"
    check(not isinstance(value, int) or isinstance(value, bool), "", value, why)
    return value


Float = Annotated[float, BeforeValidator(_yaml_float)]  # an int is fine, except in an Omega
T = TypeVar("T")
Seq = Annotated[tuple[T, ...], BeforeValidator(lambda v: tuple(v) if isinstance(v, list) else v)]
Sizes = Annotated[Seq[int], rule(lambda t: all(n >= 1 for n in t), "sizes must be >= 1")]
GE0 = rule(lambda v: v >= 0, "must be >= 0")
GE1 = rule(lambda v: v >= 1, "must be >= 1")
GT0 = rule(lambda v: v > 0, "must be > 0")
UNIT_OC = rule(lambda v: 0 < v <= 1, "must be in (0, 1]")
UNIT_CO = rule(lambda v: 0 <= v < 1, "must be in [0, 1)")
UNIT = rule(lambda v: 0 <= v <= 1, "must be in [0, 1]")


class Section(BaseModel):
    """Frozen, strict, every field required; direct construction raises ParamsError too."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)

    def __init__(self, /, *args: Any, **data: Any) -> None:
        """Fields by keyword or, as with a dataclass, in order: ``Omega(0.5, 0.5)``."""
        try:
            names = list(type(self).model_fields)[: len(args)]
            super().__init__(**dict(zip(names, args, strict=True)), **data)
        except ValidationError as err:
            raise ParamsError(one_line(err)) from None

    # Only for direct calls: nested sections validate as plain pydantic models, so their errors
    # keep their location (pydantic calls an __init__ without this mark for every nested value).
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        """An unknown key (a typo) is named with the keys this section does have."""
        for key in data if isinstance(data, Mapping) else ():
            why = f"unknown key; expected one of {', '.join(sorted(cls.model_fields))}"
            check(key in cls.model_fields, str(key), NO_VALUE, why)
        return data


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """A YAML file's top-level mapping; a missing file or bad YAML is one ParamsError line."""
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{path}: file not found") from None
    except yaml.YAMLError as err:
        raise ParamsError(f"{path}: not valid YAML: {err}") from None
    if not isinstance(data, dict):
        raise ParamsError(f"{path}: expected a mapping at the top level")
    return data


# --- Errors --------------------------------------------------------------------------------

_WHY = {
    "missing": "missing required key",
    "int_type": "expected an integer",
    "float_type": "expected a number",
    "bool_type": "expected true or false",
    "string_type": "expected a string",
    "tuple_type": "expected a list",
    "dict_type": "expected a mapping",
    "model_type": "expected a mapping of settings",
    "finite_number": "must be a finite number (not nan or inf)",
}


def _dotted(parts: typing.Iterable[int | str]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def one_line(err: ValidationError) -> str:
    """The first error of ``err`` as ``<dotted.key> = <value>: <why>``."""
    key, value, why = first_error(err)
    return f"{key}: {why}" if value is NO_VALUE else f"{key} = {value!r}: {why}"


def first_error(err: ValidationError) -> tuple[str, object, str]:
    """The first error of ``err``: its dotted key, the value there (``NO_VALUE`` for a missing
    key) and why it is refused."""
    e = err.errors(include_url=False)[0]
    loc, kind, ctx = tuple(e["loc"]), e["type"], e.get("ctx") or {}
    if kind == "params":  # one of our checks: it may name a key below loc
        loc, value, why = ((*loc, ctx["key"]) if ctx["key"] else loc), ctx["value"], ctx["why"]
    elif kind == "literal_error":
        value, why = e["input"], "must be one of " + re.sub(r" or (?=')", ", ", ctx["expected"])
    else:
        value = NO_VALUE if kind == "missing" else e["input"]
        why = _WHY.get(kind, e["msg"])
    return _dotted(loc), value, why
