"""Path images (the paper's Figs. 4-5) from a stored episode's Rerun recording."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from prefpipe.data import DataError
from prefpipe.recording import read_scene, record_episodes
from prefpipe.report.paths import PathImage, path_image, path_images
from prefpipe.shapes import Circles, Strips
from prefpipe.tasks import get_task
from tests.test_clips import random_episode
from tests.test_recording import SCENES, random_episodes


def _pixels(img: PathImage, points: np.ndarray) -> np.ndarray:
    """The image's RGB at world ``points`` (the image spans ``bounds`` edge to edge)."""
    rgb = np.asarray(Image.open(io.BytesIO(img.png)).convert("RGB"))
    h, w = rgb.shape[:2]
    assert (w, h) == img.size
    x0, x1, y0, y1 = img.bounds
    col = np.clip(((points[:, 0] - x0) / (x1 - x0) * w).astype(int), 0, w - 1)
    row = np.clip(((y1 - points[:, 1]) / (y1 - y0) * h).astype(int), 0, h - 1)
    return rgb[row, col]


@pytest.fixture(scope="module")
def social(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """A recorded social navigation episode and its stored robot positions [T, 2]."""
    task = get_task("social_nav")
    (ep,) = random_episodes(task, 1, 300, {})
    path = tmp_path_factory.mktemp("rec") / "social.rrd"
    record_episodes(task, [ep], path, "social-test", env_seeds=[0])
    names = list(task.feature_names)
    return path, ep.features[:, [names.index("robot_x"), names.index("robot_y")]]


def test_read_scene_gives_back_what_the_task_drew(social: tuple[Path, np.ndarray]) -> None:
    path, robot = social
    static, steps = read_scene(path)
    assert set(static) == SCENES["social_nav"][0] and set(steps) == SCENES["social_nav"][1]
    assert isinstance(static["walls"], Strips) and isinstance(steps["robot"][0], Circles)
    assert sorted(steps["robot"]) == list(range(len(robot) + 1))  # every state, and the last
    # the state after step t is frame t + 1; y is up again (the recording stores it negated)
    got = np.array([steps["robot"][t + 1].centers[0] for t in range(len(robot))])
    np.testing.assert_allclose(got, robot, atol=1e-5)


def test_path_image_is_deterministic_and_its_trail_passes_through_the_stored_positions(
    social: tuple[Path, np.ndarray],
) -> None:
    path, robot = social
    scene = read_scene(path)
    img = path_image(scene)
    assert img.png == path_image(read_scene(path)).png  # same scene, same bytes
    assert img.png[:8] == b"\x89PNG\r\n\x1a\n"
    trail = img.trails["robot"]
    np.testing.assert_allclose(trail[1:], robot, atol=1e-5)
    # the picture is drawn there: no background-white pixel under the trail's points
    assert not (_pixels(img, robot) == 255).all(axis=1).any()
    # the people have a trail each; the goals do not move
    assert {k for k in img.trails if k.startswith("humans/")} and "rays" not in img.trails


def test_two_policies_share_one_window_and_scale(social: tuple[Path, np.ndarray]) -> None:
    path, _ = social
    task = get_task("social_nav")
    (ep,) = random_episodes(task, 1, 300, {})
    other = path.with_name("other.rrd")
    record_episodes(task, [ep], other, "other", env_seeds=[0])
    a, b = path_images([read_scene(path), read_scene(other)])
    assert a.bounds == b.bounds and a.size == b.size


def test_lunar_trail_follows_the_lander_over_the_terrain(tmp_path: Path) -> None:
    ep = random_episode(11, max_steps=120)
    path = tmp_path / "lunar.rrd"
    record_episodes(get_task("lunar"), [ep], path, "lunar-test", env_seeds=[11])
    img = path_image(read_scene(path))
    # LunarLander's observation: x, y of the body relative to the pad's centre, in half-widths
    # and half-heights of the 20 x 13.3 viewport; the pad is at y = 13.3 / 4, legs 0.6 down
    world = np.stack([ep.obs[:, 0] * 10 + 10, ep.obs[:, 1] * 20 / 3 + 40 / 12 + 0.6], axis=1)
    trail = img.trails["lander"][: len(world)]
    # the trail is the body outline's mean vertex: within 0.1 (2.3 px of 30 per unit) of it
    assert np.abs(trail - world).max() < 0.1
    assert not (_pixels(img, trail[1:]) == 255).all(axis=1).any()  # [0]: the hollow start


def test_a_file_that_is_not_a_recording_is_one_error(tmp_path: Path) -> None:
    bad = tmp_path / "x.rrd"
    bad.write_bytes(b"not a recording")
    with pytest.raises(DataError, match=r"x\.rrd"):
        read_scene(bad)
