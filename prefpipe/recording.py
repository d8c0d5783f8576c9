"""Rerun recordings (.rrd) of evaluation rollouts: the scene per step plus reward and metric curves.

Open one with ``rerun FILE.rrd``: one tab per episode, the scene next to the scalar plots. Scenes:
stored episodes hold no simulator states, so each is replayed from its seed and actions
(as :mod:`prefpipe.clips` does) and the task draws the env at every step with the shapes below
(:meth:`prefpipe.tasks.Task.draw_step`). A replay that diverges from the stored observations, or
a task without a scene, falls back to the feature tracks of :meth:`prefpipe.tasks.Task.draw`.
2D scenes are stored with y negated: Rerun's 2D views point y down. Scalars, on the sequence
timeline ``step``: env reward, R_p, the env's ``info["reward_<name>"]`` terms, the task's metric
of each step, and the caller's series (R^_beta, R^_H).

Same inputs, same bytes: no wall-clock time is written (no recording properties, no
``log_time``), chunk and row ids count from the recording name, view ids are hashed, and there is
no footer (its manifest lists columns in hash-map order, which changes per process). rerun-sdk
0.41 does not let us set each ``SetStoreInfo``'s wall-clock id and the blueprint store's random
id: :func:`_canonicalize` rewrites them in place after saving.
"""

from __future__ import annotations

import hashlib
import tempfile
import uuid
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
import rerun_bindings
from rerun.chunk import Chunk, RrdReader

from prefpipe.data import DataError, Episode
from prefpipe.io import atomic_path
from prefpipe.shapes import Arrows, Boxes, Capsules, Circles, Color, Shape, Strips
from prefpipe.tasks import Task

APPLICATION_ID = "prefpipe"
TIMELINE = "step"
OBS_ATOL = 1e-5  # replayed vs stored observations, as in prefpipe.clips
_ARCHETYPES: dict[type, Any] = {
    Circles: rr.Points2D, Arrows: rr.Arrows2D, Capsules: rr.Capsules3D, Boxes: rr.Boxes3D
}  # fmt: skip
_3D = (rr.LineStrips3D, rr.Capsules3D, rr.Boxes3D)


def _colors(colors: Color, n: int) -> np.ndarray:
    c = np.asarray(colors, dtype=np.uint8)
    c = np.broadcast_to(c, (n, len(c))) if c.ndim == 1 else c
    if c.shape[0] != n or c.shape[1] not in (3, 4):
        raise ValueError(f"colours of shape {c.shape} for {n} instances")
    return np.concatenate([c, np.full((n, 1), 255, np.uint8)], axis=1) if c.shape[1] == 3 else c


def _flip(xy: Any) -> np.ndarray:
    """World (y up) to Rerun 2D (y down)."""
    return np.asarray(xy, dtype=np.float32) * np.array([1.0, -1.0], np.float32)


def _components(shape: Shape) -> tuple[Any, int, dict[str, Any]]:
    """The archetype, instance count and per-instance component arrays of one shape."""
    if isinstance(shape, Strips):
        n = len(shape.strips)
        dim = int(np.shape(shape.strips[0])[1]) if n else 2
        strips = [_flip(s) if dim == 2 else np.asarray(s, np.float32) for s in shape.strips]
        comps: dict[str, Any] = {"strips": strips, "colors": _colors(shape.colors, n)}
        if shape.radius is not None:
            comps["radii"] = np.full(n, shape.radius, np.float32)
        return (rr.LineStrips2D if dim == 2 else rr.LineStrips3D), n, comps
    if type(shape) not in _ARCHETYPES:
        raise TypeError(f"not a recording shape: {type(shape).__name__}")
    values = {k: np.asarray(v, np.float32) for k, v in vars(shape).items() if k != "colors"}
    n = len(next(iter(values.values())))
    flat = isinstance(shape, Circles | Arrows)
    for k, v in values.items():
        values[k] = _flip(v) if flat and v.ndim == 2 else np.broadcast_to(v, (n, *v.shape[1:]))
    if isinstance(shape, Circles):
        values["positions"] = values.pop("centers")
    return _ARCHETYPES[type(shape)], n, {**values, "colors": _colors(shape.colors, n)}


# --- Deterministic chunks ------------------------------------------------------------------


class _Ids:
    """Chunk and row ids (rerun TUIDs) counted from a seed, instead of from the wall clock."""

    def __init__(self, name: str) -> None:
        digest = hashlib.sha256(name.encode()).digest()  # 8 bytes 'time', 8 bytes counter
        self._time, self._next = digest[:8], int.from_bytes(digest[8:12], "big") << 32

    def take(self, n: int) -> list[bytes]:
        first, self._next = self._next, self._next + n
        return [self._time + (first + i).to_bytes(8, "big") for i in range(n)]


def _identified(chunk: Chunk, ids: _Ids) -> Chunk:
    """``chunk`` with ids from ``ids`` (and without the wall-clock ``log_time`` timeline)."""
    rb = chunk.to_record_batch()
    if "log_time" in rb.schema.names:
        rb = rb.remove_column(rb.schema.get_field_index("log_time"))
    chunk_id, *row_ids = ids.take(1 + rb.num_rows)
    i = rb.schema.get_field_index("rerun.controls.RowId")
    rb = rb.set_column(i, rb.schema.field(i), pa.array(row_ids, type=pa.binary(16)))
    meta = {**(rb.schema.metadata or {}), b"rerun:id": f"chunk_{chunk_id.hex().upper()}".encode()}
    (out,) = Chunk.from_record_batch(rb.replace_schema_metadata(meta))
    return out


def _shape_chunk(
    entity: str, frames: Sequence[Shape], steps: Sequence[int] | None, ids: _Ids
) -> Chunk:
    """One entity's shapes, one row per step (``steps``) or a single static row (None)."""
    parts = [_components(s) for s in frames]
    if len({p[0] for p in parts}) != 1:
        raise ValueError(f"{entity}: the shape changes its type between steps")
    archetype = parts[0][0]
    comps: dict[str, Any] = {}
    for key in parts[0][2]:
        if key == "strips":
            strips = [s for p in parts for s in p[2][key]]
            same = len({len(s) for s in strips}) == 1
            comps[key] = np.stack(strips) if same else strips  # rerun's fast path: one array
        else:
            comps[key] = np.concatenate([p[2][key] for p in parts])
    columns = archetype.columns(**comps).partition([p[1] for p in parts])
    indexes = [] if steps is None else [rr.TimeColumn(TIMELINE, sequence=np.asarray(steps))]
    return _identified(Chunk.from_columns(entity, indexes=indexes, columns=columns), ids)


# --- Replay ----------------------------------------------------------------------------------

_Frames = tuple[dict[str, Shape], list[dict[str, Shape]], dict[str, np.ndarray]]
"""Static shapes, the shapes of each step, the env's reward terms per step."""


def _replay(task: Task, ep: Episode, seed: int, kw: Mapping[str, Any] | None) -> _Frames | str:
    """The scene by replaying ``ep``: steps ``0..T``, the state acted on at t, then the final
    state. A reason string if the replay diverges from the stored episode."""
    n = len(ep.act)
    env = task.make_env(kw)
    terms: dict[str, list[float]] = {}
    try:
        obs, _ = env.reset(seed=seed)
        static = task.draw_static(env.unwrapped)
        frames = []
        for t in range(n):
            got = np.asarray(obs, dtype=np.float32).reshape(ep.obs[t].shape)
            if not np.allclose(got, ep.obs[t], atol=OBS_ATOL, rtol=0):
                diff = float(np.max(np.abs(got - ep.obs[t])))
                return f"diverges from the stored observations at step {t} (by {diff:.3g})"
            frames.append(task.draw_step(env.unwrapped))
            obs, _, terminated, truncated, info = env.step(ep.act[t])
            for key, value in info.items():
                if key.startswith("reward_"):
                    terms.setdefault(key, [0.0] * t).append(float(value))
            if (terminated or truncated) and t + 1 < n:
                return f"ended after {t + 1} steps, the stored episode has {n}"
        frames.append(task.draw_step(env.unwrapped))
    finally:
        env.close()
    return static, frames, {k: np.asarray(v) for k, v in terms.items()}


def _track_frames(task: Task, ep: Episode) -> _Frames:
    """The fallback scene: the task's feature tracks as a path plus a moving point."""
    tracks = task.draw(ep.features)
    static: dict[str, Shape] = {f"{k}_path": Strips([v]) for k, v in tracks.items()}
    dot = (240, 140, 30)
    steps = range(len(ep.act))
    return static, [{k: Circles(v[[t]], 0.02, dot) for k, v in tracks.items()} for t in steps], {}


# --- Recording -------------------------------------------------------------------------------


def _frames(task: Task, ep: Episode, root: str, seed: int | None, kw: Any) -> _Frames:
    """The replayed scene if the task draws one and the replay matches, else the tracks."""
    if seed is None or type(task).draw_step is Task.draw_step:
        return _track_frames(task, ep)
    replay = _replay(task, ep, seed, kw)
    if isinstance(replay, str):
        warnings.warn(
            f"{root}: the replay of the {task.name} episode reset with seed {seed} {replay}; "
            "recording its feature tracks instead of the scene",
            stacklevel=3,
        )
        return _track_frames(task, ep)
    return replay


def _episode_chunks(
    task: Task, ep: Episode, root: str, frames: _Frames, extra: Mapping[str, Any], ids: _Ids
) -> list[Chunk]:
    static, steps, terms = frames
    chunks = [_shape_chunk(f"{root}/scene/{k}", [s], None, ids) for k, s in static.items()]
    for name in sorted({k for f in steps for k in f}):
        ts = [t for t, f in enumerate(steps) if name in f]
        chunks.append(_shape_chunk(f"{root}/scene/{name}", [steps[t][name] for t in ts], ts, ids))
    n = len(ep.act)
    series = {
        "env_reward": ep.env_reward,
        "preference_reward": task.preference_reward(ep.features),
        **terms,
        "metric": np.array([task.metric(ep.features[t : t + 1]) for t in range(n)]),
        **extra,
    }
    for name, values in series.items():
        if len(values) != n:
            raise ValueError(f"{root}: series {name} has {len(values)} steps, not {n}")
        column = rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64))
        time = rr.TimeColumn(TIMELINE, sequence=np.arange(n))
        chunks.append(
            _identified(Chunk.from_columns(f"{root}/scalars/{name}", [time], column), ids)
        )
    return chunks


def _blueprint(task: Task, views_3d: Sequence[bool], ids: _Ids, name: str) -> tuple[Any, str]:
    """One tab per episode, scene and scalars, as a memory stream whose chunks and views have
    our ids (and no ``log_time``); and the blueprint store's (random) recording id."""
    tabs = [
        rrb.Horizontal(
            (rrb.Spatial3DView if is_3d else rrb.Spatial2DView)(
                origin=f"/episode_{i}/scene", name=f"{task.name} episode {i}"
            ),
            rrb.TimeSeriesView(origin=f"/episode_{i}/scalars", name="rewards and metric"),
            column_shares=[3, 2],
            name=f"episode {i}",
        )
        for i, is_3d in enumerate(views_3d)
    ]
    root = rrb.Tabs(*tabs, active_tab=0)
    _fix_ids(root, f"{name}/root")
    raw = rrb.api.create_in_memory_blueprint(application_id=APPLICATION_ID, blueprint=root)
    with tempfile.TemporaryDirectory() as tmp:
        (path := Path(tmp) / "blueprint.rbl").write_bytes(raw.drain_as_bytes())
        reader = RrdReader(path)
        chunks = [_identified(c, ids) for c in reader.stream(store=reader.blueprints()[0])]
    stream = rr.RecordingStream._from_native(
        rerun_bindings.new_blueprint(APPLICATION_ID, make_default=False, make_thread_default=False)
    )
    storage = stream.memory_recording()
    rr.send_chunks(chunks, recording=stream)
    stream.flush()
    return storage.storage, str(rr.get_recording_id(recording=stream))


def _fix_ids(part: Any, path: str) -> None:
    """Replaces the random uuid4 of every view and container with one hashed from its path."""
    part.id = uuid.UUID(bytes=hashlib.sha256(path.encode()).digest()[:16])
    for k, child in enumerate(part.contents if isinstance(part, rrb.Container) else ()):
        _fix_ids(child, f"{path}/{k}")


def record_episodes(
    task: Task,
    episodes: Sequence[Episode],
    path: Path,
    recording_name: str,
    extra_scalars: Sequence[dict[str, np.ndarray]] | None = None,
    *,
    env_seeds: Sequence[int] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> None:
    """Writes ``episodes`` to one .rrd file (atomically), one entity subtree per episode; the
    same arguments give the same bytes.

    Args:
        extra_scalars: per episode, named ``[T]`` series (e.g. the learned rewards) to plot too.
        env_seeds: per episode, the seed it was reset with (evaluation: ``seed + i``); without
            them no episode can be replayed and every scene is the feature tracks.
        env_kwargs: extra ``gymnasium.make`` arguments the episodes ran with
            (``task.<name>.env_kwargs`` in params).
    """
    for name, seq in (("extra_scalars", extra_scalars), ("env_seeds", env_seeds)):
        if seq is not None and len(seq) != len(episodes):
            raise ValueError(f"{name} has {len(seq)} entries for {len(episodes)} episodes")
    ids = _Ids(recording_name)
    chunks: list[Chunk] = []
    views_3d: list[bool] = []
    for i, ep in enumerate(episodes):
        seed = None if env_seeds is None else int(env_seeds[i])
        frames = _frames(task, ep, f"/episode_{i}", seed, env_kwargs)
        extra = extra_scalars[i] if extra_scalars else {}
        chunks += _episode_chunks(task, ep, f"/episode_{i}", frames, extra, ids)
        shapes = [s for f in (frames[0], *frames[1][:1]) for s in f.values()]
        views_3d.append(any(_components(s)[0] in _3D for s in shapes))
    info = rr.archetypes.RecordingInfo.columns(name=[recording_name])
    chunks.append(_identified(Chunk.from_columns("/__properties", [], info), ids))
    with atomic_path(path) as tmp:
        storage, blueprint_id = _blueprint(task, views_3d, ids, recording_name)
        stream = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_name, send_properties=False
        )
        rerun_bindings.save(
            str(tmp), default_blueprint=storage, recording=stream.to_native(), write_footer=False
        )
        rr.send_chunks(chunks, recording=stream)
        stream.flush()
        stream.disconnect()
        tmp.write_bytes(_canonicalize(tmp.read_bytes(), recording_name, [blueprint_id]))


# --- Canonical bytes -------------------------------------------------------------------------


def _canonicalize(data: bytes, name: str, random_ids: Sequence[str]) -> bytes:
    """Rewrites what rerun-sdk 0.41 draws at random in a saved .rrd: the wall-clock TUID that
    starts each ``SetStoreInfo`` message (protobuf field 1, ``0a 12 09 <8 bytes> 11 <8 bytes>``)
    and the ``random_ids`` (the blueprint store's), by values hashed from ``name``. No length
    changes; without a footer nothing refers to byte positions. RuntimeError if the file is not
    laid out as rerun-sdk 0.41 writes it."""
    if data[:4] != b"RRF2":
        raise RuntimeError("not an .rrd stream (no RRF2 header)")
    out = bytearray(data)
    pos, n_info = 12, 0  # stream header: b"RRF2", SDK version, encoding options
    while pos + 16 <= len(data):  # message header: kind, length (u64 little-endian each)
        kind = int.from_bytes(data[pos : pos + 8], "little")
        body = pos + 16
        if kind == 1:  # SetStoreInfo
            if data[body : body + 3] != b"\x0a\x12\x09" or data[body + 11] != 0x11:
                raise RuntimeError(f"SetStoreInfo at byte {pos} does not start with a TUID")
            tuid = hashlib.sha256(f"{name}/store_info/{n_info}".encode()).digest()
            out[body + 3 : body + 11], out[body + 12 : body + 20] = tuid[:8], tuid[8:16]
            n_info += 1
        elif kind not in (0, 2, 3):  # End, ArrowMsg, BlueprintActivationCommand
            raise RuntimeError(f"unknown rrd message kind {kind} at byte {pos}")
        pos = body + int.from_bytes(data[pos + 8 : pos + 16], "little")
    if pos != len(data) or n_info == 0:
        raise RuntimeError("rrd messages do not add up to the file")
    result = bytes(out)
    for k, rid in enumerate(random_ids):
        fixed = hashlib.sha256(f"{name}/store/{k}".encode()).hexdigest()[: len(rid)]
        if rid.encode() not in result:
            raise RuntimeError(f"store id {rid} not found in the rrd")
        result = result.replace(rid.encode(), fixed.encode())
    return result


# --- Reading a scene back ------------------------------------------------------------------

Scene = tuple[dict[str, Shape], dict[str, dict[int, Shape]]]
"""One episode's static shapes, and per entity its shape at each step it was drawn."""


def _unpack_colors(packed: Sequence[int]) -> np.ndarray:
    """Rerun's 0xRRGGBBAA colours as ``[N, 4]`` uint8."""
    c = np.asarray(packed, dtype=np.uint32)
    return np.stack([(c >> s) & 0xFF for s in (24, 16, 8, 0)], axis=1).astype(np.uint8)


def _shape_of(archetype: str, row: Mapping[str, Any]) -> Shape | None:
    """The shape that :func:`_components` wrote as one row of ``archetype``'s columns (None for
    an archetype this reader does not know)."""
    col = {k.split(":", 1)[1]: v for k, v in row.items() if k.startswith(f"{archetype}:")}
    colors = _unpack_colors(col.get("colors") or [])

    def arr(key: str, dim: int) -> np.ndarray:
        return np.asarray(col[key], dtype=np.float64).reshape(-1, dim)

    def unflip(a: np.ndarray) -> np.ndarray:
        return a * np.array([1.0, -1.0])

    if archetype in ("LineStrips2D", "LineStrips3D"):
        dim = 2 if archetype.endswith("2D") else 3
        strips = [np.asarray(s, dtype=np.float64).reshape(-1, dim) for s in col["strips"]]
        strips = [unflip(s) for s in strips] if dim == 2 else strips
        radii = col.get("radii")
        return Strips(strips, colors, float(radii[0]) if radii else None)
    if archetype == "Points2D":
        return Circles(unflip(arr("positions", 2)), np.asarray(col["radii"], float), colors)
    if archetype == "Arrows2D":
        return Arrows(unflip(arr("origins", 2)), unflip(arr("vectors", 2)), colors)
    if archetype == "Capsules3D":
        return Capsules(
            arr("translations", 3),
            arr("quaternions", 4),
            np.asarray(col["lengths"], float),
            np.asarray(col["radii"], float),
            colors,
        )
    if archetype == "Boxes3D":
        return Boxes(arr("centers", 3), arr("half_sizes", 3), arr("quaternions", 4), colors)
    return None


def read_scene(path: Path, episode: int = 0) -> Scene:
    """The scene of one episode of a recording that :func:`record_episodes` wrote: what the
    task drew (:meth:`Task.draw_static`, :meth:`Task.draw_step`, or the feature tracks of the
    fallback), in world coordinates (y up again), without the scalars.

    Raises:
        DataError: ``path`` is not a readable recording or holds no such episode.
    """
    root = f"/episode_{episode}/scene/"
    static: dict[str, Shape] = {}
    steps: dict[str, dict[int, Shape]] = {}
    try:
        with warnings.catch_warnings():  # we write no footer (see the module doc)
            warnings.simplefilter("ignore")
            reader = RrdReader(path)
            stores = reader.recordings()
            chunks = list(reader.stream(store=stores[0])) if stores else []
    except (OSError, ValueError, RuntimeError) as err:
        raise DataError(f"{path}: not a readable Rerun recording ({err})") from None
    for chunk in chunks:
        entity = chunk.entity_path
        if not entity.startswith(root):
            continue
        name = entity[len(root) :]
        rb = chunk.to_record_batch()
        names = [n for n in rb.schema.names if ":" in n]
        if not names:
            continue
        archetype = names[0].split(":", 1)[0]
        cols = {n: rb.column(n).to_pylist() for n in names}
        times = rb.column(TIMELINE).to_pylist() if TIMELINE in rb.schema.names else None
        for i in range(rb.num_rows):
            shape = _shape_of(archetype, {n: cols[n][i] for n in names})
            if shape is None:
                continue
            if times is None:
                static[name] = shape
            else:
                steps.setdefault(name, {})[int(times[i])] = shape
    if not static and not steps:
        raise DataError(f"{path}: no scene of episode {episode} in this recording")
    return static, {k: dict(sorted(v.items())) for k, v in steps.items()}
