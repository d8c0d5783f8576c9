"""Rerun recordings: full scenes from replayed episodes, read back with rerun's own loader, and
the same bytes for the same inputs (also across processes)."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from prefpipe.data import Episode
from prefpipe.recording import Capsules, Strips, _canonicalize, record_episodes
from prefpipe.tasks import Task, get_task

RERUN = Path(sys.executable).parent / "rerun"
SCENES = {
    "lunar": ({"terrain", "helipad"}, {"lander"}),
    "hopper": ({"floor"}, {"body"}),
    "social_nav": ({"walls"}, {"goals", "humans", "rays", "robot", "sfm_force", "velocities"}),
}
"""Per task: the static and the per-step scene entities."""
REWARD_TERMS = {
    "lunar": set(),
    "hopper": {"reward_forward", "reward_ctrl", "reward_survive"},
    "social_nav": {"reward_goal", "reward_collision", "reward_time", "reward_progress"},
}


def random_episodes(task: Task, n: int, steps: int, env_kwargs: dict) -> list[Episode]:
    """``n`` episodes of random actions, episode i reset with seed i, at most ``steps`` long."""
    out = []
    for i in range(n):
        env = task.make_env(env_kwargs)
        env.action_space.seed(100 + i)
        obs, _ = env.reset(seed=i)
        rows: list[tuple] = []
        done = terminated = False
        while not done:
            act = env.action_space.sample()
            nxt, r, terminated, truncated, info = env.step(act)
            rows.append((obs, act, r, info))
            obs, done = nxt, bool(terminated or truncated)
        env.close()
        o = np.array([r[0] for r in rows], np.float32)
        out.append(
            Episode(
                obs=o,
                act=np.array([r[1] for r in rows], np.float32),
                env_reward=np.array([r[2] for r in rows], np.float32),
                features=task.features(o, [r[3] for r in rows]),
                terminated=bool(terminated),
            )
        )
    return out


def read_entities(path: Path) -> dict[str, tuple[int, int] | None]:
    """Entity path -> (first, last) step, or None for static data, of the recording store."""
    with warnings.catch_warnings():  # no footer, on purpose (see prefpipe.recording)
        warnings.filterwarnings("ignore", "RRD file has no footer")
        reader = RrdReader(path)
    (store,) = reader.recordings()
    ranges: dict[str, tuple[int, int] | None] = {}
    for chunk in reader.stream(store=store):
        if chunk.is_static:
            ranges[chunk.entity_path] = None
            continue
        assert chunk.timeline_names == ["step"], chunk.timeline_names  # no wall-clock timeline
        steps = chunk.to_record_batch().column("step").to_numpy()
        lo, hi = int(steps.min()), int(steps.max())
        old = ranges.get(chunk.entity_path)
        ranges[chunk.entity_path] = (min(lo, old[0]), max(hi, old[1])) if old else (lo, hi)
    return ranges


@pytest.mark.parametrize("name", sorted(SCENES))
def test_recording_has_scene_and_scalars(name: str, tmp_path: Path) -> None:
    task = get_task(name)
    kwargs = {"max_episode_steps": 25}
    eps = random_episodes(task, 2, 25, kwargs)
    extra = [{"learned_human_reward": np.arange(len(e.act), dtype=np.float32)} for e in eps]
    path = tmp_path / "rec.rrd"
    record_episodes(task, eps, path, f"{name}-test", extra, env_seeds=[0, 1], env_kwargs=kwargs)

    got = read_entities(path)
    static, moving = SCENES[name]
    for i, ep in enumerate(eps):
        t = len(ep.act)
        root = f"/episode_{i}"
        for k in static:
            assert got[f"{root}/scene/{k}"] is None
        for k in moving:  # steps 0..T: the states acted on, then the final state
            assert got[f"{root}/scene/{k}"] == (0, t)
        series = {"env_reward", "preference_reward", "metric", "learned_human_reward"}
        for k in series | REWARD_TERMS[name]:
            assert got[f"{root}/scalars/{k}"] == (0, t - 1)
    assert got["/__properties"] is None
    reader = RrdReader(path)
    assert len(reader.blueprints()) == 1
    check = subprocess.run(
        [str(RERUN), "rrd", "verify", "--check-footers", "false", str(path)],
        capture_output=True,
        text=True,
    )
    assert check.returncode == 0, check.stderr


_RECORD_SCRIPT = """
import sys
import warnings
from pathlib import Path
from prefpipe.tasks import get_task
from tests.test_recording import random_episodes
from prefpipe.recording import record_episodes
task = get_task("social_nav")
kw = {"max_episode_steps": 15}
eps = random_episodes(task, 2, 15, kw)
record_episodes(task, eps, Path(sys.argv[1]), "same", env_seeds=[0, 1], env_kwargs=kw)
"""


def test_same_inputs_give_the_same_bytes(tmp_path: Path) -> None:
    task = get_task("social_nav")
    kw = {"max_episode_steps": 15}
    eps = random_episodes(task, 2, 15, kw)
    a, b, c = tmp_path / "a.rrd", tmp_path / "b.rrd", tmp_path / "c.rrd"
    record_episodes(task, eps, a, "same", env_seeds=[0, 1], env_kwargs=kw)
    record_episodes(task, eps, b, "same", env_seeds=[0, 1], env_kwargs=kw)
    assert a.read_bytes() == b.read_bytes()
    # Another process draws other hash-map seeds and another wall clock.
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-c", _RECORD_SCRIPT, str(c)], check=True, cwd=root, env=env)
    assert a.read_bytes() == c.read_bytes()
    record_episodes(task, eps, c, "other", env_seeds=[0, 1], env_kwargs=kw)
    assert a.read_bytes() != c.read_bytes()  # the name seeds the ids


def test_diverging_replay_falls_back_to_feature_tracks(tmp_path: Path) -> None:
    task = get_task("lunar")
    kw = {"max_episode_steps": 20}
    (ep,) = random_episodes(task, 1, 20, kw)
    bad = Episode(ep.obs + 0.1, ep.act, ep.env_reward, ep.features, ep.terminated)
    path = tmp_path / "rec.rrd"
    with pytest.warns(UserWarning, match="diverges from the stored observations at step 0"):
        record_episodes(task, [bad], path, "bad", env_seeds=[0], env_kwargs=kw)
    got = read_entities(path)
    assert got["/episode_0/scene/lander_path"] is None
    assert got["/episode_0/scene/lander"] == (0, len(ep.act) - 1)
    assert "/episode_0/scene/terrain" not in got
    assert "/episode_0/scalars/env_reward" in got


def test_wrong_number_of_seeds_is_an_error(tmp_path: Path) -> None:
    task = get_task("lunar")
    (ep,) = random_episodes(task, 1, 5, {"max_episode_steps": 5})
    with pytest.raises(ValueError, match="env_seeds has 2 entries for 1 episodes"):
        record_episodes(task, [ep], tmp_path / "r.rrd", "x", env_seeds=[0, 1])
    assert not (tmp_path / "r.rrd").exists()


def test_hopper_capsules_match_mujoco_geoms() -> None:
    task = get_task("hopper")
    env = task.make_env()
    env.reset(seed=3)
    for _ in range(5):
        env.step(env.action_space.sample())
    caps = task.draw_step(env)["body"]
    assert isinstance(caps, Capsules)
    u = env.unwrapped
    body = np.flatnonzero(u.model.geom_type == 3)
    x, y, z, w = np.asarray(caps.quaternions).T  # rotate local +z by each quaternion
    axis = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
    centres = caps.translations + axis * (np.asarray(caps.lengths) / 2)[:, None]
    np.testing.assert_allclose(centres, u.data.geom_xpos[body], atol=1e-6)
    np.testing.assert_allclose(axis, u.data.geom_xmat[body].reshape(-1, 3, 3)[:, :, 2], atol=1e-6)
    env.close()


def test_lunar_outline_surrounds_the_lander() -> None:
    task = get_task("lunar")
    env = task.make_env()
    env.reset(seed=0)
    outline = task.draw_step(env)["lander"]
    assert isinstance(outline, Strips)
    body = outline.strips[0]  # the hull's fixture, closed
    np.testing.assert_allclose(body[0], body[-1])
    pos = np.array(env.unwrapped.lander.position)
    assert np.all(body.min(axis=0) < pos) and np.all(pos < body.max(axis=0))
    env.close()


def test_canonicalize_rejects_a_foreign_file() -> None:
    with pytest.raises(RuntimeError, match="RRF2"):
        _canonicalize(b"PK\x03\x04 not an rrd", "x", [])
