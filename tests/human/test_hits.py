"""MTurk HIT input CSV and HIT template."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pandas as pd
import pytest

from prefpipe.data import DataError
from prefpipe.human.hits import (
    clip_filename,
    render_hit_template,
    write_hit_input_csv,
    write_hit_template,
)


@pytest.fixture
def queries() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "query_id": [3, 0, 1, 2, 7],
            "round": [0, 0, 1, 1, 0],
            "episode_a": [0] * 5,
            "start_a": [0] * 5,
            "episode_b": [1] * 5,
            "start_b": [0] * 5,
        }
    )


def test_clip_filename() -> None:
    assert clip_filename("lunar", 12, "a") == "lunar_q00012_a.mp4"
    assert clip_filename("lunar", 12, "b") == "lunar_q00012_b.mp4"
    with pytest.raises(ValueError):
        clip_filename("lunar", 1, "c")  # type: ignore[arg-type]


def test_hit_input_csv_rows_and_urls(tmp_path: Path, queries: pd.DataFrame) -> None:
    path = tmp_path / "hits" / "round0.csv"
    n = write_hit_input_csv(queries, "https://bucket.example/lunar/", "lunar", 0, path)
    assert n == 3
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["query_id", "task", "video_left_url", "video_right_url"]
    assert [r["query_id"] for r in rows] == ["0", "3", "7"]
    assert {r["task"] for r in rows} == {"lunar"}
    assert rows[1]["video_left_url"] == "https://bucket.example/lunar/lunar_q00003_a.mp4"
    assert rows[1]["video_right_url"] == "https://bucket.example/lunar/lunar_q00003_b.mp4"
    # no trailing slash works the same
    write_hit_input_csv(queries, "https://bucket.example/lunar", "lunar", 1, path)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["query_id"] for r in rows] == ["1", "2"]
    assert rows[0]["video_left_url"] == "https://bucket.example/lunar/lunar_q00001_a.mp4"


def test_hit_input_csv_empty_round_is_an_error(tmp_path: Path, queries: pd.DataFrame) -> None:
    path = tmp_path / "round9.csv"
    with pytest.raises(DataError, match="round 9 holds no query"):
        write_hit_input_csv(queries, "https://x", "lunar", 9, path)
    assert not path.exists()


def test_hit_template(tmp_path: Path) -> None:
    path = tmp_path / "hit.html"
    write_hit_template(path, 'Watch both <script>alert("x")</script> & pick; costs ${price}')
    html = path.read_text()
    assert "<crowd-form" in html and "</crowd-form>" in html
    assert 'src="https://assets.crowd.aws/crowd-html-elements.js"' in html
    assert 'src="${video_left_url}"' in html and 'src="${video_right_url}"' in html
    assert re.search(r'<crowd-radio-group name="choice" required>', html)
    for value in ("left", "right", "cant_tell", "not_comparable"):
        assert f'<crowd-radio-button name="{value}" value="{value}">' in html
    assert html.count("<crowd-radio-button ") == 4
    # the submit guard that makes the choice required
    assert "preventDefault" in html
    # instructions escaped; their ${...} cannot become an MTurk placeholder
    assert "<script>alert" not in html
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt; &amp; pick" in html
    assert "${price}" not in html and "&#36;{price}" in html
    placeholders = set(re.findall(r"\$\{(\w+)\}", html))
    assert placeholders <= {"query_id", "task", "video_left_url", "video_right_url"}


def test_template_is_deterministic() -> None:
    assert render_hit_template("x") == render_hit_template("x")
