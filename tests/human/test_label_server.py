"""The local labelling page: answers land in an MTurk-shaped CSV and survive a restart, and only
a valid form of a page this server rendered, posted from that page, is recorded."""

from __future__ import annotations

import csv
import re
import socket
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest

from prefpipe.data import DataError
from prefpipe.human.answers import PAGE_CSV_COLUMNS
from prefpipe.human.hits import clip_filename, write_hit_input_csv
from prefpipe.human.label_server import (
    MAX_PAGE_AGE_S,
    LabelServer,
    LabelServerError,
    PortInUseError,
    make_server,
)
from prefpipe.human.mturk import import_answers
from prefpipe.human.published import Published, hit_input_name, read_published

TASK = "lunar"


def publish(queries: pd.DataFrame, rnd: int, folder: Path) -> Published:
    """What export_hits publishes for round ``rnd``, read back as the import reads it."""
    hits = folder / "hits"
    write_hit_input_csv(queries, "https://example.com/clips", TASK, rnd, hits / hit_input_name(rnd))
    return read_published(hits)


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


def hidden(page: str, name: str) -> str:
    m = re.search(rf'name="{name}" value="([^"]*)"', page)
    assert m, f"no field {name} on the page"
    return m[1]


def post(
    base: str, headers: dict[str, str] | None = None, fresh: bool = True, **form: str
) -> tuple[int, str, str]:
    """POSTs an answer as the page would: csrf_token and shown_at from a fresh page load unless
    given (``fresh=False`` sends only ``form``)."""
    if fresh:
        page = get(base)[2].decode()
        form.setdefault("csrf_token", hidden(page, "csrf_token"))
        form.setdefault("shown_at", hidden(page, "shown_at"))
    data = urllib.parse.urlencode(form).encode()
    req = urllib.request.Request(base + "answer", data=data, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, r.url, r.read().decode()
    except urllib.error.HTTPError as err:
        return err.code, "", err.read().decode()


def qid_on(page: str) -> int:
    return int(hidden(page, "query_id"))


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def serve_round(queries: pd.DataFrame, clips_dir: Path, out: Path, rnd: int = 0) -> LabelServer:
    return make_server(TASK, rnd, queries, clips_dir, out, port=0, quiet=True)


def test_answer_restart_and_import(tmp_path: Path, queries: pd.DataFrame, clips_dir: Path) -> None:
    out = tmp_path / "human" / "local.csv"
    t0 = time.time()
    with running(serve_round(queries, clips_dir, out)) as url:
        status, _, body = get(url)
        page = body.decode()
        assert status == 200
        for bid in ("btn-left", "btn-right", "btn-cant-tell", "btn-not-comparable"):
            assert f'id="{bid}"' in page
        assert 'id="worker"' in page
        assert f"/clips/{clip_filename(TASK, 0, 'a')}" in page
        assert qid_on(page) == 0
        # alice answers queries 0 (having watched it 30 s) and 1; the redirect shows her next
        shown = f"{float(hidden(page, 'shown_at')) - 30:.3f}"
        status, final, page = post(url, worker="alice", query_id="0", choice="left", shown_at=shown)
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
    elapsed = time.time() - t0

    rows = read_rows(out)
    assert list(rows[0]) == list(PAGE_CSV_COLUMNS)
    assert [r["WorkerId"] for r in rows] == ["alice", "alice", "bob", "alice"]
    assert [r["Answer.choice"] for r in rows] == ["left", "cant_tell", "right", "not_comparable"]
    assert {r["AssignmentStatus"] for r in rows} == {"Submitted"}
    assert len({r["AssignmentId"] for r in rows}) == 4
    work = [int(r["WorkTimeInSeconds"]) for r in rows]
    assert 30 <= work[0] <= 30 + elapsed + 1  # the page's shown_at, not a guess
    assert all(0 <= w <= elapsed + 1 for w in work[1:])
    assert rows[0]["Input.video_right_url"].endswith(clip_filename(TASK, 0, "b"))

    res = import_answers([out], queries, TASK, published=publish(queries, 0, tmp_path))
    assert res.rejects.empty
    assert len(res.answers) == 4
    assert res.answers["work_time_s"].tolist() == [float(w) for w in work]
    lab = res.labels.set_index("query_id")
    assert tuple(lab.loc[0, ["pref_a", "pref_b"]]) == (0.5, 0.5)  # alice left, bob right: tie
    assert lab.loc[0, "n_answers"] == 2
    assert tuple(lab.loc[1, ["pref_a", "pref_b"]]) == (0.5, 0.5)
    assert tuple(lab.loc[2, ["pref_a", "pref_b"]]) == (0.0, 0.0)


def test_page_answers_count_only_for_the_published_round_it_served(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    out = tmp_path / "local.csv"
    with running(serve_round(queries, clips_dir, out, rnd=1)) as url:  # round 1: queries 3, 4
        post(url, worker="alice", query_id="3", choice="left")
        post(url, worker="alice", query_id="4", choice="right")
    rows = read_rows(out)
    # an edited row: it claims the page served round 0, but query 3 was published in round 1
    edited = dict(rows[0], HITId="local-lunar-r0-q00003", AssignmentId="edited", WorkerId="eve")
    with open(out, "a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(PAGE_CSV_COLUMNS)).writerow(edited)
    only_round0 = publish(queries, 0, tmp_path)
    res = import_answers([out], queries, TASK, published=only_round0)
    assert res.answers.empty and len(res.rejects) == 3
    hits = tmp_path / "hits"
    assert res.rejects["reason"].tolist() == [
        f"answered on the local page: round 1 was not published in {hits} (rounds [0])",
        f"answered on the local page: round 1 was not published in {hits} (rounds [0])",
        f"answered on the local page: query 3 was not published in round 0 of {hits}",
    ]
    both = publish(queries, 1, tmp_path)  # now round 1 is exported too
    res = import_answers([out], queries, TASK, published=both)
    assert res.answers["query_id"].tolist() == [3, 4]
    assert res.rejects["reason"].tolist() == [
        f"answered on the local page: query 3 was not published in round 0 of {hits}"
    ]
    # a page answer whose clip URL is not the page's (an MTurk URL pasted in) is not the page's
    moved = dict(rows[1], AssignmentId="moved", **{"Input.video_left_url": "https://x/a.mp4"})
    with open(out, "a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(PAGE_CSV_COLUMNS)).writerow(moved)
    res = import_answers([out], queries, TASK, published=both)
    assert res.rejects["reason"].iloc[-1] == (
        "Input.video_left_url 'https://x/a.mp4' is not the local page's '/clips/lunar_q00004_a.mp4'"
    )
    assert len(res.answers) + len(res.rejects) == res.n_rows == 4


def test_bad_answers_are_refused(tmp_path: Path, queries: pd.DataFrame, clips_dir: Path) -> None:
    out = tmp_path / "local.csv"
    with running(serve_round(queries, clips_dir, out)) as url:
        assert post(url, worker="", query_id="0", choice="left")[0] == 400
        assert post(url, worker="a\nb", query_id="0", choice="left")[0] == 400
        assert post(url, worker="x" * 101, query_id="0", choice="left")[0] == 400
        assert post(url, worker="w", query_id="0", choice="maybe")[0] == 400
        assert post(url, worker="w", query_id="3", choice="left")[0] == 400  # other round
        assert post(url, worker="w", query_id="zz", choice="left")[0] == 400
        status, _, page = post(url, worker="w", query_id="0", choice="left", extra="1")
        assert status == 400 and "unexpected form field &#39;extra&#39;" in page
        assert get(url + "nope")[0] == 404
    assert not out.exists()


@pytest.mark.parametrize(
    ("shown_at", "message"),
    [
        ("-inf", "not a finite time"),
        ("inf", "not a finite time"),
        ("nan", "not a finite time"),
        ("-1e300", "more than 24 hours ago"),
        ("0", "more than 24 hours ago"),
        ("1e300", "lies in the future"),
        ("abc", "not a time in seconds"),
        ("", "not a time in seconds"),
    ],
)
def test_bad_shown_at_is_refused(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path, shown_at: str, message: str
) -> None:
    out = tmp_path / "local.csv"
    with running(serve_round(queries, clips_dir, out)) as url:
        status, _, page = post(url, worker="w", query_id="0", choice="left", shown_at=shown_at)
        assert status == 400 and message in page
        future = f"{time.time() + 3600:.3f}"
        status, _, page = post(url, worker="w", query_id="0", choice="left", shown_at=future)
        assert status == 400 and "lies in the future" in page
        old = f"{time.time() - MAX_PAGE_AGE_S - 60:.3f}"
        assert post(url, worker="w", query_id="0", choice="left", shown_at=old)[0] == 400
    assert not out.exists()


def test_cross_origin_post_is_refused(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    out = tmp_path / "local.csv"
    with running(serve_round(queries, clips_dir, out)) as url:
        port = urllib.parse.urlsplit(url).port
        form = {"worker": "w", "query_id": "0", "choice": "left"}
        # a form on another site, posted by the worker's browser (Origin set by the browser)
        status, _, body = post(url, headers={"Origin": "http://evil.example"}, **form)
        assert status == 403 and "another site" in body
        # DNS rebinding: evil.example resolves to 127.0.0.1, so Origin and Host both name it
        evil = {"Origin": f"http://evil.example:{port}", "Host": f"evil.example:{port}"}
        assert post(url, headers=evil, **form)[0] == 403
        assert get(url, {"Host": f"evil.example:{port}"})[0] == 403  # no token to steal
        assert get(url + "clips/" + clip_filename(TASK, 0, "a"), {"Host": "evil.example"})[0] == 403
        assert post(url, headers={"Host": f"127.0.0.1:{port + 1}"}, **form)[0] == 403
        assert post(url, headers={"Origin": "null"}, **form)[0] == 403
        # the page's own origin, and localhost for a loopback server, are accepted
        assert get(url, {"Host": f"localhost:{port}"})[0] == 200
        assert post(url, headers={"Origin": url.rstrip("/")}, **form)[0] == 200
    assert [r["WorkerId"] for r in read_rows(out)] == ["w"]


def test_missing_or_wrong_csrf_token_is_refused(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    out = tmp_path / "local.csv"
    form = {"worker": "w", "query_id": "0", "choice": "left"}
    with running(serve_round(queries, clips_dir, out)) as url:
        page = get(url)[2].decode()
        token, shown = hidden(page, "csrf_token"), hidden(page, "shown_at")
        assert post(url, fresh=False, shown_at=shown, **form)[0] == 403
        status, _, body = post(url, csrf_token="", **form)
        assert status == 403 and "no csrf_token" in body
        forged = token[:-1] + ("0" if token[-1] != "0" else "1")
        status, _, body = post(url, csrf_token=forged, **form)
        assert status == 403 and "not issued by this server" in body
        assert post(url, csrf_token="x\u00e9.y", **form)[0] == 403  # non-ASCII: no crash
        issued, nonce, _ = token.split(".")
        assert post(url, csrf_token=f"{int(issued) - 1}.{nonce}.{_}", **form)[0] == 403
        # two tokens of two page loads differ
        assert hidden(get(url)[2].decode(), "csrf_token") != token
    assert not out.exists()
    # a token of an earlier server (before a restart) is not valid on the new one
    with running(serve_round(queries, clips_dir, out)) as url:
        status, _, body = post(url, csrf_token=token, **form)
        assert status == 403 and "reload the page" in body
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
        status, _, body = get(url + "clips/" + name, {"Range": "bytes=-5"})
        assert status == 206 and body == data[-5:]
        assert get(url + "clips/" + name, {"Range": f"bytes={len(data) + 5}-"})[0] == 416
        assert get(url + "clips/..%2Fsecret.mp4")[0] == 404
        assert get(url + "clips/../secret.mp4")[0] == 404
        assert get(url + "clips/%2E%2E/secret.mp4")[0] == 404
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
    res = import_answers([out], queries, TASK, published=publish(queries, 0, tmp_path))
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


def test_port_in_use_and_wildcard_host(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        with pytest.raises(PortInUseError) as err:
            make_server(TASK, 0, queries, clips_dir, tmp_path / "o.csv", port=port, quiet=True)
        assert str(err.value) == f"port {port} on 127.0.0.1 is in use; choose another with --port"
    with pytest.raises(LabelServerError, match="wildcard"):
        make_server(TASK, 0, queries, clips_dir, tmp_path / "o.csv", host="0.0.0.0", port=0)


def test_serve_command_port_in_use_is_one_line(
    tmp_path: Path, queries: pd.DataFrame, clips_dir: Path
) -> None:
    from typer.testing import CliRunner

    from stages.label_serve import app

    q = tmp_path / "queries.parquet"
    queries.to_parquet(q, index=False)
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        args = ["label", "serve", "--task", TASK, "--round", "0", "--queries", str(q)]
        args += ["--clips", str(clips_dir), "--out", str(tmp_path / "o.csv"), "--port", str(port)]
        res = CliRunner().invoke(app, args)
    assert res.exit_code == 2, res.output
    assert (
        res.output.strip()
        == f"Error: port {port} on 127.0.0.1 is in use; choose another with --port"
    )
    assert not (tmp_path / "o.csv").exists()
