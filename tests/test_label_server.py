"""The local labelling page: answers land in an MTurk-shaped CSV and survive a restart."""

from __future__ import annotations

import csv
import threading
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest

from prefpipe.data import DataError
from prefpipe.hits import clip_filename
from prefpipe.label_server import ANSWER_CSV_COLUMNS, LabelServer, make_server
from prefpipe.mturk import import_answers

TASK = "lunar"


@pytest.fixture
def queries() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "query_id": [0, 1, 2, 3, 4],
            "round": [0, 0, 0, 1, 1],
            "episode_a": [0] * 5,
            "start_a": [0] * 5,
            "episode_b": [1] * 5,
            "start_b": [0] * 5,
        }
    )


@pytest.fixture
def clips_dir(tmp_path: Path) -> Path:
    d = tmp_path / "clips"
    d.mkdir()
    for q in range(5):
        for side in ("a", "b"):
            (d / clip_filename(TASK, q, side)).write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(50))
    return d


@contextmanager
def running(server: LabelServer) -> Iterator[str]:
    t = threading.Thread(target=server.serve_forever, args=(0.02,), daemon=True)
    t.start()
    try:
        yield server.url
    finally:
        server.shutdown()
        server.server_close()
        t.join(5)


def get(url: str, headers: dict[str, str] | None = None) -> tuple[int, str, bytes]:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, r.url, r.read()
    except urllib.error.HTTPError as err:
        return err.code, url, err.read()


def post(base: str, **form: str) -> tuple[int, str, str]:
    data = urllib.parse.urlencode(form).encode()
    try:
        with urllib.request.urlopen(base + "answer", data=data, timeout=5) as r:
            return r.status, r.url, r.read().decode()
    except urllib.error.HTTPError as err:
        return err.code, "", err.read().decode()


def qid_on(page: str) -> int:
    marker = 'name="query_id" value="'
    i = page.index(marker) + len(marker)
    return int(page[i : page.index('"', i)])


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def serve_round(queries: pd.DataFrame, clips_dir: Path, out: Path, rnd: int = 0) -> LabelServer:
    return make_server(TASK, rnd, queries, clips_dir, out, port=0, quiet=True)


def test_answer_restart_and_import(tmp_path: Path, queries: pd.DataFrame, clips_dir: Path) -> None:
    out = tmp_path / "human" / "local.csv"
    with running(serve_round(queries, clips_dir, out)) as url:
        status, _, body = get(url)
        page = body.decode()
        assert status == 200
        for bid in ("btn-left", "btn-right", "btn-cant-tell", "btn-not-comparable"):
            assert f'id="{bid}"' in page
        assert 'id="worker"' in page
        assert f"/clips/{clip_filename(TASK, 0, 'a')}" in page
        assert qid_on(page) == 0
        # alice answers queries 0 and 1; the redirect shows her next query
        status, final, page = post(url, worker="alice", query_id="0", choice="left", shown_at="0")
        assert status == 200 and "worker=alice" in final and qid_on(page) == 1
        assert out.exists() and len(read_rows(out)) == 1  # on disk immediately
        status, _, page = post(url, worker="alice", query_id="1", choice="cant_tell")
        assert qid_on(page) == 2
        # bob starts at the first query
        status, _, page = post(url, worker="bob", query_id="0", choice="right")
        assert qid_on(page) == 1

    # restart: nothing lost, alice resumes at query 2
    with running(serve_round(queries, clips_dir, out)) as url:
        _, _, body = get(url + "?worker=alice")
        assert qid_on(body.decode()) == 2
        # a repeated answer (double click, old tab) is not written twice
        post(url, worker="alice", query_id="0", choice="right")
        assert len(read_rows(out)) == 3
        status, _, page = post(url, worker="alice", query_id="2", choice="not_comparable")
        assert "All queries of this round are answered" in page
        assert 'id="btn-left"' not in page

    rows = read_rows(out)
    assert list(rows[0]) == list(ANSWER_CSV_COLUMNS)
    assert [r["WorkerId"] for r in rows] == ["alice", "alice", "bob", "alice"]
    assert [r["Answer.choice"] for r in rows] == ["left", "cant_tell", "right", "not_comparable"]
    assert {r["AssignmentStatus"] for r in rows} == {"Submitted"}
    assert len({r["AssignmentId"] for r in rows}) == 4
    assert all(int(r["WorkTimeInSeconds"]) >= 0 for r in rows)
    assert rows[0]["Input.video_right_url"].endswith(clip_filename(TASK, 0, "b"))

    res = import_answers([out], queries, TASK)
    assert res.rejects.empty
    assert len(res.answers) == 4
    lab = res.labels.set_index("query_id")
    assert tuple(lab.loc[0, ["pref_a", "pref_b"]]) == (0.5, 0.5)  # alice left, bob right: tie
    assert lab.loc[0, "n_answers"] == 2
    assert tuple(lab.loc[1, ["pref_a", "pref_b"]]) == (0.5, 0.5)
    assert tuple(lab.loc[2, ["pref_a", "pref_b"]]) == (0.0, 0.0)


def test_bad_answers_are_refused(tmp_path: Path, queries: pd.DataFrame, clips_dir: Path) -> None:
    out = tmp_path / "local.csv"
    with running(serve_round(queries, clips_dir, out)) as url:
        assert post(url, worker="", query_id="0", choice="left")[0] == 400
        assert post(url, worker="a\nb", query_id="0", choice="left")[0] == 400
        assert post(url, worker="x" * 101, query_id="0", choice="left")[0] == 400
        assert post(url, worker="w", query_id="0", choice="maybe")[0] == 400
        assert post(url, worker="w", query_id="3", choice="left")[0] == 400  # other round
        assert post(url, worker="w", query_id="zz", choice="left")[0] == 400
        assert get(url + "nope")[0] == 404
    assert not out.exists()


def test_html_is_escaped(tmp_path: Path, queries: pd.DataFrame, clips_dir: Path) -> None:
    out = tmp_path / "local.csv"
    evil = '<script>alert("x")</script>'
    with running(make_server(evil, 0, queries, clips_dir, out, port=0, quiet=True)) as url:
        _, _, body = get(url + "?worker=" + urllib.parse.quote('"><b>bob'))
        page = body.decode()
        assert "<script>alert" not in page and "&lt;script&gt;" in page
        assert '"><b>bob' not in page and "&#34;&gt;&lt;b&gt;bob" in page


def test_clips_are_served_safely(tmp_path: Path, queries: pd.DataFrame, clips_dir: Path) -> None:
    (tmp_path / "secret.mp4").write_bytes(b"secret")
    name = clip_filename(TASK, 1, "a")
    data = (clips_dir / name).read_bytes()
    with running(serve_round(queries, clips_dir, tmp_path / "o.csv")) as url:
        status, _, body = get(url + "clips/" + name)
        assert status == 200 and body == data
        status, _, body = get(url + "clips/" + name, {"Range": "bytes=4-11"})
        assert status == 206 and body == data[4:12]
        assert get(url + "clips/..%2Fsecret.mp4")[0] == 404
        assert get(url + "clips/../secret.mp4")[0] == 404
        assert get(url + "clips/missing.mp4")[0] == 404


def test_restart_survives_a_torn_last_line(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    out = tmp_path / "local.csv"
    with running(serve_round(queries, clips_dir, out)) as url:
        post(url, worker="alice", query_id="0", choice="left")
    with open(out, "a") as f:
        f.write("torn,row")  # a crash mid-write, no newline
    with running(serve_round(queries, clips_dir, out)) as url:
        post(url, worker="alice", query_id="1", choice="right")
    res = import_answers([out], queries, TASK)
    assert res.answers["query_id"].tolist() == [0, 1]
    assert len(res.rejects) == 1 and "fields" in res.rejects["reason"].iloc[0]


def test_other_csv_is_not_appended_to(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    out = tmp_path / "other.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(DataError, match=r"other\.csv"):
        serve_round(queries, clips_dir, out)
    with pytest.raises(DataError, match="round 7"):
        serve_round(queries, clips_dir, tmp_path / "x.csv", rnd=7)
