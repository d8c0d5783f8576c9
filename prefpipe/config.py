"""Typed, validated view of ``params.yaml``.

One frozen dataclass per params section. :func:`load_params` reads the YAML file, rejects unknown
keys and wrong types, runs each section's range checks, and raises :class:`ParamsError` with the
file, the dotted key and the offending value, before any stage does work.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml


class ParamsError(ValueError):
    """A params file holds a missing, unknown, mistyped or out-of-range value."""


def _check(cond: bool, key: str, value: object, why: str) -> None:
    if not cond:
        raise ParamsError(f"{key} = {value!r}: {why}")


@dataclass(frozen=True)
class PPOConfig:
    """Stable-Baselines3 PPO hyperparameters of one task."""

    n_envs: int = 16
    n_steps: int = 1024
    batch_size: int = 64
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.999
    gae_lambda: float = 0.98
    ent_coef: float = 0.01
    clip_range: float = 0.2
    net_arch: tuple[int, ...] = (128, 128)
    normalize_obs: bool = False
    """Wrap the env in VecNormalize (observations only; rewards are never normalized)."""

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs"):
            _check(getattr(self, name) >= 1, name, getattr(self, name), "must be >= 1")
        _check(self.learning_rate > 0, "learning_rate", self.learning_rate, "must be > 0")
        _check(0 < self.gamma <= 1, "gamma", self.gamma, "must be in (0, 1]")
        _check(0 < self.gae_lambda <= 1, "gae_lambda", self.gae_lambda, "must be in (0, 1]")
        _check(self.ent_coef >= 0, "ent_coef", self.ent_coef, "must be >= 0")
        _check(all(n >= 1 for n in self.net_arch), "net_arch", self.net_arch, "sizes must be >= 1")


@dataclass(frozen=True)
class TaskConfig:
    """Per-task settings: budgets, PPO, segments and the oracle's preference term."""

    ppo: PPOConfig = field(default_factory=PPOConfig)
    baseline_steps: int = 500_000
    sweep_steps: int = 100_000
    segment_length: int = 50
    preference_weight: float = 1.0
    """Weight of R_p in the oracle's R_H = R_beta + preference_weight * R_p."""
    tie_threshold: float = 0.5
    """The oracle answers (0.5, 0.5) when the two segments' R_H sums differ by less than this."""
    clip_fps: float = 20.0
    """Frames per second of the query clips: a segment of k steps plays for k / clip_fps s."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check(self.clip_fps > 0, "clip_fps", self.clip_fps, "must be > 0")
        _check(self.baseline_steps >= 0, "baseline_steps", self.baseline_steps, "must be >= 0")
        _check(self.sweep_steps >= 0, "sweep_steps", self.sweep_steps, "must be >= 0")
        _check(self.segment_length >= 2, "segment_length", self.segment_length, "must be >= 2")
        _check(self.tie_threshold >= 0, "tie_threshold", self.tie_threshold, "must be >= 0")


@dataclass(frozen=True)
class OnlineConfig:
    """Schedule for collecting oracle queries on the policy's own rollouts while it trains."""

    enabled: bool = True
    queries_per_update: int = 20
    update_every_steps: int = 20_000
    max_queries: int = 300
    """Cap on all labelled queries, the initial ones included."""

    def __post_init__(self) -> None:
        for name in ("queries_per_update", "max_queries"):
            _check(getattr(self, name) >= 0, name, getattr(self, name), "must be >= 0")
        _check(
            self.update_every_steps >= 1,
            "update_every_steps",
            self.update_every_steps,
            "must be >= 1",
        )


@dataclass(frozen=True)
class BaselineConfig:
    """Stage 1: how pi_beta is trained."""

    reward: Literal["env", "estimated"] = "estimated"
    seed: int = 0
    """``env``: PPO on the env reward R_beta. ``estimated``: PPO on R^_beta, learned online from a
    0%-error oracle on R_beta (the paper's choice for Hopper and LunarLander)."""
    initial_queries: int = 200
    """Queries labelled on the random initial policy's rollouts before the first PPO update."""
    online: OnlineConfig = field(
        default_factory=lambda: OnlineConfig(
            queries_per_update=50, update_every_steps=25_000, max_queries=1000
        )
    )

    def __post_init__(self) -> None:
        _check(self.initial_queries >= 1, "initial_queries", self.initial_queries, "must be >= 1")
        _check(
            self.initial_queries <= self.online.max_queries,
            "initial_queries",
            self.initial_queries,
            f"must be <= online.max_queries ({self.online.max_queries})",
        )


@dataclass(frozen=True)
class RewardModelConfig:
    """Reward models R^ (both R^_beta and R^_H): an ensemble of tanh MLPs."""

    hidden: tuple[int, ...] = (256, 256, 256)
    ensemble_size: int = 3
    epochs: int = 30
    refit_epochs: int = 5
    """Epochs of each warm-started refit during online query collection."""
    batch_size: int = 32
    """Queries per gradient step."""
    learning_rate: float = 3e-4
    weight_decay: float = 1e-5
    val_fraction: float = 0.2
    noise_prob: float = 0.1
    """Chance that an answer is uniformly random, in the Bradley-Terry likelihood."""
    seed: int = 0

    def __post_init__(self) -> None:
        _check(0 <= self.noise_prob < 1, "noise_prob", self.noise_prob, "must be in [0, 1)")
        _check(self.ensemble_size >= 1, "ensemble_size", self.ensemble_size, "must be >= 1")
        _check(all(n >= 1 for n in self.hidden), "hidden", self.hidden, "sizes must be >= 1")
        for name in ("epochs", "refit_epochs", "batch_size"):
            _check(getattr(self, name) >= 1, name, getattr(self, name), "must be >= 1")
        _check(self.learning_rate > 0, "learning_rate", self.learning_rate, "must be > 0")
        _check(0 <= self.val_fraction < 1, "val_fraction", self.val_fraction, "must be in [0, 1)")


@dataclass(frozen=True)
class RolloutsConfig:
    """Stage 2: episodes of pi_beta to cut queries from."""

    episodes: int = 60
    seed: int = 1000
    deterministic: bool = False
    """Sample actions from the policy (False) for a varied dataset, or take its mean (True)."""

    def __post_init__(self) -> None:
        _check(self.episodes >= 1, "episodes", self.episodes, "must be >= 1")


@dataclass(frozen=True)
class QueriesConfig:
    """Stage 3: uniformly random segment pairs, split into rounds."""

    n_queries: int = 300
    rounds: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        _check(self.n_queries >= 1, "n_queries", self.n_queries, "must be >= 1")
        _check(
            1 <= self.rounds <= self.n_queries,
            "rounds",
            self.rounds,
            f"must be in [1, n_queries={self.n_queries}]",
        )


@dataclass(frozen=True)
class LabelConfig:
    """Stage 4: who answers the queries."""

    source: Literal["oracle", "human"] = "oracle"
    """``oracle``: the synthetic oracle labels every query. ``human``: the answers imported from
    ``data/human/<task>/*.csv`` (MTurk batch results or the local labelling page) are the labels,
    and the sweep collects no oracle queries online."""
    error_rate: float = 0.1
    """Probability that the synthetic oracle flips a strict preference (paper: 10%)."""
    seed: int = 0

    def __post_init__(self) -> None:
        _check(0 <= self.error_rate < 1, "error_rate", self.error_rate, "must be in [0, 1)")


@dataclass(frozen=True)
class HumanConfig:
    """Human studies: query clips, MTurk HITs, and how imported answers become labels."""

    aggregate: Literal["majority", "mean"] = "majority"
    """How several workers' answers to one query become one label."""
    render_rounds: tuple[int, ...] = (0,)
    """Rounds of the query table whose clips and HIT files are produced."""
    base_url: str = "https://example.com/prefpipe-clips"
    """Where you will host the clips for MTurk; the HIT input CSV builds the clip URLs from it."""
    instructions: str = (
        "Watch both clips. Which robot behaves the way you prefer? Choose left or right; "
        "choose can't tell if they seem equally good, and not comparable if the two clips show "
        "situations too different to compare."
    )

    def __post_init__(self) -> None:
        _check(
            all(r >= 0 for r in self.render_rounds),
            "render_rounds",
            self.render_rounds,
            "rounds are numbered from 0",
        )


@dataclass(frozen=True)
class SweepConfig:
    """Stage 6: policies bootstrapped from pi_beta for each Omega."""

    online: OnlineConfig = field(default_factory=OnlineConfig)
    """With the synthetic oracle: more queries on the item's own rollouts while it trains, on top
    of the label stage's queries (the paper: 20 every 20k steps up to 300 in all)."""


@dataclass(frozen=True)
class EvaluateConfig:
    """Stage 7: fixed-seed evaluation episodes."""

    episodes: int = 20
    seed: int = 10_000
    deterministic: bool = True
    record_episodes: int = 1
    """Episodes per policy written to the Rerun recording."""

    def __post_init__(self) -> None:
        _check(self.episodes >= 1, "episodes", self.episodes, "must be >= 1")
        _check(
            0 <= self.record_episodes <= self.episodes,
            "record_episodes",
            self.record_episodes,
            f"must be in [0, episodes={self.episodes}]",
        )


@dataclass(frozen=True)
class Omega:
    """An objective preference (Omega_beta, Omega_H) with Omega_beta + Omega_H = 1."""

    beta: float
    human: float

    def __post_init__(self) -> None:
        for name in ("beta", "human"):
            _check(0 <= getattr(self, name) <= 1, name, getattr(self, name), "must be in [0, 1]")
        _check(
            abs(self.beta + self.human - 1) < 1e-6,
            "beta + human",
            self.beta + self.human,
            f"Omega_beta + Omega_H must be 1 (got beta={self.beta}, human={self.human})",
        )


@dataclass(frozen=True)
class Params:
    """The whole of ``params.yaml``."""

    tasks: tuple[str, ...]
    seeds: tuple[int, ...]
    omegas: tuple[Omega, ...]
    task: dict[str, TaskConfig]
    profile: str = "default"
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    reward_model: RewardModelConfig = field(default_factory=RewardModelConfig)
    rollouts: RolloutsConfig = field(default_factory=RolloutsConfig)
    queries: QueriesConfig = field(default_factory=QueriesConfig)
    label: LabelConfig = field(default_factory=LabelConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    human: HumanConfig = field(default_factory=HumanConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)

    def __post_init__(self) -> None:
        from prefpipe.tasks import available_tasks

        _check(len(self.tasks) >= 1, "tasks", list(self.tasks), "list at least one task")
        _check(len(self.seeds) >= 1, "seeds", list(self.seeds), "list at least one seed")
        _check(len(self.omegas) >= 1, "omegas", list(self.omegas), "list at least one Omega")
        for name in self.tasks:
            _check(
                name in available_tasks(),
                "tasks",
                name,
                f"unknown task; available: {', '.join(sorted(available_tasks()))}",
            )
            _check(name in self.task, f"task.{name}", None, "missing settings for a listed task")
        _check(
            len(set(self.seeds)) == len(self.seeds),
            "seeds",
            list(self.seeds),
            "seeds must be distinct",
        )
        for r in self.human.render_rounds:
            _check(
                r < self.queries.rounds,
                "human.render_rounds",
                list(self.human.render_rounds),
                f"round {r} does not exist (queries.rounds = {self.queries.rounds})",
            )
        humans = [o.human for o in self.omegas]
        _check(
            len(set(humans)) == len(humans),
            "omegas",
            humans,
            "each Omega must be listed once (Omega_H values must be distinct)",
        )

    def task_config(self, name: str) -> TaskConfig:
        """Settings of one task, with a clear error for a task missing from params."""
        if name not in self.task:
            raise ParamsError(f"task.{name}: no settings for this task in params")
        return self.task[name]


# --- Loading -------------------------------------------------------------------------------


def _convert(tp: Any, value: Any, key: str) -> Any:
    """Converts one YAML value to the annotated type ``tp``, or raises ParamsError at ``key``."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ParamsError(f"{key} = {value!r}: expected a mapping of settings")
        return _build(tp, value, key)  # type: ignore[arg-type]
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ParamsError(f"{key} = {value!r}: must be one of {', '.join(map(repr, allowed))}")
        return value
    if origin is tuple:
        (item_tp, _) = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ParamsError(f"{key} = {value!r}: expected a list")
        return tuple(_convert(item_tp, v, f"{key}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        _, val_tp = typing.get_args(tp)
        if not isinstance(value, Mapping):
            raise ParamsError(f"{key} = {value!r}: expected a mapping")
        return {str(k): _convert(val_tp, v, f"{key}.{k}") for k, v in value.items()}
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(args[0], value, key)
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamsError(f"{key} = {value!r}: expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamsError(f"{key} = {value!r}: expected an integer")
        return value
    if tp is float:
        if isinstance(value, str):
            try:
                return float(value)  # YAML reads "3e-4" as a string
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamsError(f"{key} = {value!r}: expected a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ParamsError(f"{key} = {value!r}: expected a string")
        return value
    raise TypeError(f"unsupported config type {tp!r} at {key}")


def _build(cls: type, data: Mapping[str, Any], prefix: str) -> Any:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ParamsError(
            f"{where}{unknown[0]}: unknown key; expected one of {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], key)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ParamsError(f"{key}: missing required key")
    try:
        return cls(**kwargs)
    except ParamsError as err:
        msg = str(err)
        if prefix and not msg.startswith(prefix):
            msg = f"{prefix}.{msg}"
        raise ParamsError(msg) from None


def params_from_dict(data: Mapping[str, Any], source: str = "params.yaml") -> Params:
    """Builds and validates :class:`Params` from a parsed YAML mapping."""
    for i, omega in enumerate(data.get("omegas") or []):
        for key, value in omega.items() if isinstance(omega, Mapping) else ():
            if isinstance(value, int) and not isinstance(value, bool):
                raise ParamsError(
                    f"{source}: omegas[{i}].{key} = {value}: write it as {value}.0 (DVC names "
                    "the sweep's artifact paths after the number as written)"
                )
    try:
        return typing.cast(Params, _build(Params, data, ""))
    except ParamsError as err:
        raise ParamsError(f"{source}: {err}") from None


def load_params(path: Path | str = "params.yaml") -> Params:
    """Reads and validates a params file.

    Raises:
        ParamsError: naming the file, the dotted key and the bad value.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{path}: file not found") from None
    except yaml.YAMLError as err:
        raise ParamsError(f"{path}: not valid YAML: {err}") from None
    if not isinstance(data, Mapping):
        raise ParamsError(f"{path}: expected a mapping at the top level")
    return params_from_dict(data, str(path))
