"""Import of MTurk batch results: every defect rejected with a reason, nothing lost, every file
of the folder read or named, and the newest status of a re-downloaded assignment wins."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from prefpipe.data import DataError
from prefpipe.human.answers import REJECT_COLUMNS, normalize_choice
from prefpipe.human.batch import answer_files, parse_task_answers, parse_time
from prefpipe.human.hits import write_hit_input_csv
from prefpipe.human.mturk import aggregate_choices, import_answers
from prefpipe.human.published import Published, PublishedHit, hit_input_name, read_published

TASK = "lunar"
HEADER = [
    "HITId",
    "HITTypeId",
    "AssignmentId",
    "WorkerId",
    "AssignmentStatus",
    "WorkTimeInSeconds",
    "Input.query_id",
    "Input.task",
    "Input.video_left_url",
    "Input.video_right_url",
    "Answer.choice",
]


@pytest.fixture
def queries() -> pd.DataFrame:
    n = 6
    return pd.DataFrame(
        {
            "query_id": range(n),
            "round": [0] * n,
            "episode_a": [0] * n,
            "start_a": [0] * n,
            "episode_b": [1] * n,
            "start_b": [0] * n,
        }
    )


def published(queries: pd.DataFrame, **inputs: str) -> Published:
    """Every query of the table published in its round, with the clip URLs of :func:`row`."""
    hits = {
        int(q): PublishedHit(
            int(r),
            f"hits/round{r}.csv line {i + 2}",
            {
                "query_id": str(q),
                "task": TASK,
                "video_left_url": "https://x/a.mp4",
                "video_right_url": "https://x/b.mp4",
                **inputs,
            },
        )
        for i, (q, r) in enumerate(zip(queries["query_id"], queries["round"], strict=True))
    }
    return Published(Path("hits"), hits)


_counter = iter(range(10**6))


def row(qid: object = 0, worker: str = "W1", choice: str = "left", **kw: str) -> dict[str, str]:
    n = next(_counter)
    r = {
        "HITId": f"H{qid}",
        "HITTypeId": "T",
        "AssignmentId": f"A{n}",
        "WorkerId": worker,
        "AssignmentStatus": "Submitted",
        "WorkTimeInSeconds": "12",
        "Input.query_id": str(qid),
        "Input.task": TASK,
        "Input.video_left_url": "https://x/a.mp4",
        "Input.video_right_url": "https://x/b.mp4",
        "Answer.choice": choice,
    }
    r.update(kw)
    return r


def write(path: Path, rows: list[dict[str, str]], header: list[str] = HEADER) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return path


def test_per_field_answers_map_to_labels(tmp_path: Path, queries: pd.DataFrame) -> None:
    p = write(
        tmp_path / "b.csv",
        [
            row(0, choice="left"),
            row(1, choice="right"),
            row(2, choice="cant_tell"),
            row(3, choice="not_comparable"),
            row(4, choice="Can't tell"),
        ],
    )
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.rejects.empty
    assert res.n_rows == 5
    got = res.labels.set_index("query_id")[["pref_a", "pref_b"]].apply(tuple, axis=1).to_dict()
    assert got == {0: (1, 0), 1: (0, 1), 2: (0.5, 0.5), 3: (0, 0), 4: (0.5, 0.5)}
    assert set(res.labels["source"]) == {"human"}
    assert res.labels["n_answers"].tolist() == [1] * 5
    assert res.answers["WorkerId"].tolist() == ["W1"] * 5
    assert res.answers["work_time_s"].tolist() == [12.0] * 5


@pytest.mark.parametrize(
    ("cell", "expected"),
    [
        ('[{"choice": {"left": true, "right": false, "cant_tell": false}}]', "left"),
        ('[{"choice": {"left": false, "right": true, "not_comparable": false}}]', "right"),
        ('[{"choice": "cant_tell"}]', "cant_tell"),
        ('{"choice": "not_comparable"}', "not_comparable"),
        # crowd-radio-group's per-button output (AWS docs: {"btn1": {"yes": true}, ...})
        ('[{"left": {"left": false}, "right": {"right": true}}]', "right"),
        ('[{"cant_tell": {"on": true}, "left": {"on": false}}]', "cant_tell"),
    ],
)
def test_json_task_answers_forms(
    tmp_path: Path, queries: pd.DataFrame, cell: str, expected: str
) -> None:
    header = [*HEADER[:-1], "Answer.taskAnswers"]
    p = write(tmp_path / "b.csv", [row(0, **{"Answer.taskAnswers": cell})], header)
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.rejects.empty, res.rejects["reason"].tolist()
    assert res.answers["choice"].tolist() == [expected]


@pytest.mark.parametrize(
    "cell",
    [
        "",
        "not json",
        "[]",
        '[{"choice": "maybe"}]',
        '[{"choice": {"left": true, "right": true}}]',
        '[{"choice": {"left": false, "right": false}}]',
        '[{"choice": 3}]',
        "[1]",
        '[{"choice": "left"}, {"choice": "right"}]',
        "[" * 5000 + "]" * 5000,
    ],
)
def test_bad_json_answers_are_rejected(tmp_path: Path, queries: pd.DataFrame, cell: str) -> None:
    header = [*HEADER[:-1], "Answer.taskAnswers"]
    p = write(tmp_path / "b.csv", [row(0, **{"Answer.taskAnswers": cell})], header)
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.answers.empty
    assert len(res.rejects) == 1
    assert res.labels.empty


def test_every_defect_is_rejected_with_its_reason(tmp_path: Path, queries: pd.DataFrame) -> None:
    good = row(0, worker="W1")
    rows = [
        good,  # line 2: accepted
        row(1, AssignmentStatus="Rejected"),  # 3
        row(99),  # 4: unknown query
        row(1, **{"Input.task": "hopper"}),  # 5: wrong task
        dict(good, WorkerId="W2", **{"Input.query_id": "2"}),  # 6: duplicate AssignmentId
        row(1, choice=""),  # 7: empty answer
        row(1, choice="maybe"),  # 8: unknown answer
        row(0, worker="W1", choice="right"),  # 9: same worker, same query again
        row("x1"),  # 10: query id not an integer
        row(1, worker=""),  # 11: empty worker
        row(1, AssignmentStatus="Pending"),  # 12: unknown status
        row(1, AssignmentId=""),  # 13: empty assignment id
        row(1, worker="W1"),  # 14: accepted
    ]
    p = write(tmp_path / "b.csv", rows)
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.answers["row"].tolist() == [2, 14]
    reasons = dict(zip(res.rejects["row"], res.rejects["reason"], strict=True))
    assert sorted(reasons) == list(range(3, 14))
    assert "Rejected" in reasons[3]
    assert "query_id 99 is not in the queries" in reasons[4]
    assert "'hopper'" in reasons[5]
    assert "AssignmentId" in reasons[6] and "earlier" in reasons[6]
    assert "empty answer" in reasons[7]
    assert "unknown answer" in reasons[8]
    assert "already answered query 0" in reasons[9]
    assert "not an integer" in reasons[10]
    assert "empty WorkerId" in reasons[11]
    assert "Pending" in reasons[12]
    assert "empty AssignmentId" in reasons[13]
    assert set(res.rejects["file"]) == {str(p)}
    raw = json.loads(res.rejects.set_index("row").loc[4, "raw"])
    assert raw["Input.query_id"] == "99"
    # the earlier answer of W1 to query 0 is kept, not the later one
    assert res.labels.set_index("query_id").loc[0, "pref_a"] == 1.0


def test_duplicates_across_files_reject_the_later(tmp_path: Path, queries: pd.DataFrame) -> None:
    r = row(0, worker="W1")
    a = write(tmp_path / "a.csv", [r])
    b = write(tmp_path / "b.csv", [dict(r, **{"Answer.choice": "right"})])
    res = import_answers([a, b], queries, TASK, published=published(queries))
    assert res.answers["file"].tolist() == [str(a)]
    assert res.rejects["file"].tolist() == [str(b)]
    assert res.rejects["row"].tolist() == [2]
    assert "same status" in res.rejects["reason"].iloc[0]
    assert "answer differs" in res.rejects["reason"].iloc[0]
    assert res.rejects["superseded_by"].tolist() == [f"{a} line 2"]


TIMED = [*HEADER, "SubmitTime", "ApprovalTime", "RejectionTime", "Approve", "Reject"]


def set_mtime(path: Path, when: float) -> Path:
    os.utime(path, (when, when))
    return path


def test_redownloaded_batch_with_a_rejection_wins(tmp_path: Path, queries: pd.DataFrame) -> None:
    # The old download sorts after the new one and was modified later (copied, say): the times
    # in the rows still say which status is newer.
    ok = row(0, worker="W1", SubmitTime="Wed Jan 15 10:12:02 PST 2025")
    bad = row(1, worker="W2", SubmitTime="Wed Jan 15 10:13:00 PST 2025")
    new = write(
        tmp_path / "Batch_1_batch_results (1).csv",
        [
            dict(ok, AssignmentStatus="Approved", ApprovalTime="Thu Jan 16 09:00:00 PST 2025"),
            dict(bad, AssignmentStatus="Rejected", RejectionTime="Thu Jan 16 09:00:05 PST 2025"),
        ],
        TIMED,
    )
    old = write(tmp_path / "Batch_1_batch_results.csv", [ok, bad], TIMED)
    set_mtime(new, 1_000_000)
    files = answer_files(tmp_path)
    assert files == [new, old]
    res = import_answers(files, queries, TASK, published=published(queries))
    assert res.answers["WorkerId"].tolist() == ["W1"]  # W2's answer is not used
    assert res.answers["file"].tolist() == [str(new)]
    rej = res.rejects.set_index(["file", "row"])
    assert "rejected on MTurk" in rej.loc[(str(new), 3), "reason"]
    assert rej.loc[(str(old), 3), "superseded_by"] == f"{new} line 3"
    assert "superseded by" in rej.loc[(str(old), 3), "reason"]
    assert "'Rejected'" in rej.loc[(str(old), 3), "reason"]
    assert rej.loc[(str(old), 2), "superseded_by"] == f"{new} line 2"
    assert len(res.answers) + len(res.rejects) == res.n_rows == 4


def test_without_times_the_newer_file_wins(tmp_path: Path, queries: pd.DataFrame) -> None:
    r = row(0, worker="W1")
    old = set_mtime(write(tmp_path / "b_old.csv", [r]), 1_000_000)
    new = set_mtime(write(tmp_path / "a_new.csv", [dict(r, AssignmentStatus="Rejected")]), 2e6)
    res = import_answers(answer_files(tmp_path), queries, TASK, published=published(queries))
    assert res.answers.empty
    rej = res.rejects.set_index("file")
    assert "rejected on MTurk" in rej.loc[str(new), "reason"]
    assert rej.loc[str(old), "superseded_by"] == f"{new} line 2"
    assert "its file was modified after this row's" in rej.loc[str(old), "reason"]
    # the same times on both files: nothing tells which is newer, so neither is used
    set_mtime(old, 2e6)
    res = import_answers(answer_files(tmp_path), queries, TASK, published=published(queries))
    assert res.answers.empty and len(res.rejects) == 2
    assert all("conflicting statuses" in why for why in res.rejects["reason"])
    # Approved after Rejected (a reversed rejection) is used when it is newer
    again = write(tmp_path / "c.csv", [dict(r, AssignmentStatus="Approved")])
    set_mtime(again, 3e6)
    res = import_answers(answer_files(tmp_path), queries, TASK, published=published(queries))
    assert res.answers["file"].tolist() == [str(again)]


def test_reject_column_counts_as_a_reject(tmp_path: Path, queries: pd.DataFrame) -> None:
    rows = [
        row(0, "W1", Reject=""),
        row(1, "W1", Reject="answered at random", Approve=""),
        row(2, "W1", Reject="  "),  # blank: not a reject
    ]
    p = write(tmp_path / "b.csv", rows, TIMED)
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.answers["query_id"].tolist() == [0, 2]
    assert res.rejects["row"].tolist() == [3]
    assert "Reject" in res.rejects["reason"].iloc[0]
    assert "answered at random" in res.rejects["reason"].iloc[0]
    # a Reject mark in an older copy of the assignment rejects the copy that is used
    a = write(tmp_path / "old.csv", [dict(rows[0], Reject="bot")], TIMED)
    b = write(tmp_path / "new.csv", [dict(rows[0], AssignmentStatus="Approved")], TIMED)
    set_mtime(a, 1e6)
    set_mtime(b, 2e6)
    res = import_answers([a, b], queries, TASK, published=published(queries))
    assert res.answers.empty
    assert "marked this assignment Reject in" in res.rejects.set_index("file").loc[str(b), "reason"]


def test_every_file_of_the_folder_is_read_or_named(tmp_path: Path, queries: pd.DataFrame) -> None:
    d = tmp_path / "human"
    d.mkdir()
    (d / ".gitkeep").write_text("")
    upper = write(d / "Batch_2.CSV", [row(1)])
    lower = write(d / "batch_1.csv", [row(0)])
    assert answer_files(d) == [upper, lower]  # .CSV is a CSV: imported, not skipped
    assert (
        len(import_answers(answer_files(d), queries, TASK, published=published(queries)).answers)
        == 2
    )
    write(d / "Batch_3.csv.txt", [row(2)])
    (d / "notes.xlsx").write_bytes(b"PK")
    (d / "old").mkdir()
    with pytest.raises(DataError) as err:
        answer_files(d)
    msg = str(err.value)
    assert msg.startswith(f"{d}: 3 file(s) here would not be read")
    assert "Batch_3.csv.txt (saved with the extension '.csv.txt'; rename it to 'Batch_3.csv'" in msg
    assert "notes.xlsx (not a .csv file)" in msg
    assert "old (a folder" in msg
    assert ".gitkeep" not in msg and "batch_1.csv" not in msg
    assert answer_files(tmp_path / "missing") == []


def test_work_time_out_of_range_is_unknown(tmp_path: Path, queries: pd.DataFrame) -> None:
    big = "1" + "0" * 300  # what the old page stored for shown_at = -1e300
    rows = [row(q, WorkTimeInSeconds=t) for q, t in enumerate(["7", big, "-3", "inf", "x", ""])]
    res = import_answers(
        [write(tmp_path / "b.csv", rows)], queries, TASK, published=published(queries)
    )
    assert res.rejects.empty
    got = res.answers["work_time_s"].tolist()
    assert got[0] == 7.0 and all(math.isnan(t) for t in got[1:])


def test_parse_time_forms() -> None:
    assert parse_time("Wed Jan 15 10:12:02 PST 2025") == datetime(2025, 1, 15, 18, 12, 2, 0, UTC)
    assert parse_time("Mon Jul 14 10:00:00 PDT 2025") == datetime(2025, 7, 14, 17, tzinfo=UTC)
    assert parse_time("2025-01-15T18:12:02+00:00") == datetime(2025, 1, 15, 18, 12, 2, tzinfo=UTC)
    assert parse_time("2025-01-15T18:12:02") == datetime(2025, 1, 15, 18, 12, 2, tzinfo=UTC)
    for bad in ("", " ", "yesterday", "Wed Jan 15 10:12:02 XYZ 2025", "Wed Jan 45 10:12 PST 2025"):
        assert parse_time(bad) is None


def test_ragged_row_is_rejected(tmp_path: Path, queries: pd.DataFrame) -> None:
    p = tmp_path / "b.csv"
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(HEADER)
    w.writerow(list(row(0).values()))
    w.writerow(["only", "three", "fields"])
    w.writerow([])  # blank line: not a row
    w.writerow(list(row(1).values()))
    p.write_text(buf.getvalue())
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.n_rows == 3
    assert res.answers["row"].tolist() == [2, 5]
    assert res.rejects["row"].tolist() == [3]
    assert "3 fields" in res.rejects["reason"].iloc[0]


def test_row_numbers_follow_lines_with_embedded_newlines(
    tmp_path: Path, queries: pd.DataFrame
) -> None:
    p = write(
        tmp_path / "b.csv",
        [row(0, **{"Input.video_left_url": "a\nb"}), row(99)],
    )
    res = import_answers([p], queries, TASK, published=published(queries, video_left_url="a\nb"))
    assert res.rejects["row"].tolist() == [4]  # the first record spans lines 2-3


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty file"),
        (b"\xff\xfe\x00b\x00i\x00n", "not a UTF-8"),
        (b"a,b\x00,c\n1,2,3\n", "NUL"),
        ("\n".join(["Just some prose, not a table"] * 3).encode(), "missing column 'AssignmentId'"),
        (",".join(HEADER[:-1]).encode() + b"\n", "missing column 'Answer.choice'"),
        (",".join(h for h in HEADER if h != "Input.task").encode() + b"\n", "'Input.task'"),
        (",".join([*HEADER, "WorkerId"]).encode() + b"\n", "more than once"),
        (";".join(HEADER).encode() + b"\n", "missing column"),
    ],
)
def test_bad_file_stops_with_one_clear_error(
    tmp_path: Path, queries: pd.DataFrame, content: bytes, message: str
) -> None:
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    with pytest.raises(DataError, match=message) as err:
        import_answers([p], queries, TASK, published=published(queries))
    assert str(p) in str(err.value)


def test_utf8_bom_is_accepted(tmp_path: Path, queries: pd.DataFrame) -> None:
    p = write(tmp_path / "b.csv", [row(0)])
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    assert len(import_answers([p], queries, TASK, published=published(queries)).answers) == 1


def test_majority_and_mean_aggregation(tmp_path: Path, queries: pd.DataFrame) -> None:
    rows = [
        row(0, "W1", "left"),
        row(0, "W2", "left"),
        row(0, "W3", "right"),  # 2:1 left
        row(1, "W1", "left"),
        row(1, "W2", "right"),  # tie left/right
        row(2, "W1", "right"),
        row(2, "W2", "not_comparable"),
        row(2, "W3", "cant_tell"),  # 1:1:1 tie
        row(3, "W1", "not_comparable"),
        row(3, "W2", "not_comparable"),
    ]
    p = write(tmp_path / "b.csv", rows)
    maj = import_answers(
        [p], queries, TASK, "majority", published=published(queries)
    ).labels.set_index("query_id")
    assert tuple(maj.loc[0, ["pref_a", "pref_b"]]) == (1.0, 0.0)
    assert tuple(maj.loc[1, ["pref_a", "pref_b"]]) == (0.5, 0.5)
    assert tuple(maj.loc[2, ["pref_a", "pref_b"]]) == (0.5, 0.5)
    assert tuple(maj.loc[3, ["pref_a", "pref_b"]]) == (0.0, 0.0)
    assert maj["n_answers"].tolist() == [3, 2, 3, 2]
    mean = import_answers(
        [p], queries, TASK, "mean", published=published(queries)
    ).labels.set_index("query_id")
    assert mean.loc[0, "pref_a"] == pytest.approx(2 / 3)
    assert mean.loc[0, "pref_b"] == pytest.approx(1 / 3)
    assert tuple(mean.loc[1, ["pref_a", "pref_b"]]) == (0.5, 0.5)
    # not_comparable left out: mean of right (0,1) and cant_tell (0.5,0.5)
    assert tuple(mean.loc[2, ["pref_a", "pref_b"]]) == (0.25, 0.75)
    assert tuple(mean.loc[3, ["pref_a", "pref_b"]]) == (0.0, 0.0)


def test_aggregate_choices_rules() -> None:
    assert aggregate_choices(["right", "right", "left"], "majority") == (0.0, 1.0)
    assert aggregate_choices(["cant_tell", "cant_tell", "left"], "majority") == (0.5, 0.5)
    assert aggregate_choices(["left", "not_comparable"], "majority") == (0.5, 0.5)
    with pytest.raises(ValueError, match="no answers"):
        aggregate_choices([], "mean")


def test_bad_aggregate_is_refused(tmp_path: Path, queries: pd.DataFrame) -> None:
    p = write(tmp_path / "b.csv", [row(0)])
    with pytest.raises(ValueError, match="median"):
        import_answers([p], queries, TASK, "median", published=published(queries))  # type: ignore[arg-type]


def test_normalize_and_parse_helpers() -> None:
    assert normalize_choice("  Not Comparable ") == "not_comparable"
    assert normalize_choice("cant-tell") == "cant_tell"
    with pytest.raises(ValueError):
        normalize_choice("leftish")
    assert parse_task_answers('[{"choice": {"left": true}}]') == "left"


def test_empty_file_with_header_gives_empty_tables(tmp_path: Path, queries: pd.DataFrame) -> None:
    p = write(tmp_path / "b.csv", [])
    res = import_answers([p], queries, TASK, published=published(queries))
    assert res.n_rows == 0 and res.labels.empty and res.rejects.empty
    assert list(res.labels.columns) == ["query_id", "pref_a", "pref_b", "source", "n_answers"]
    assert list(res.rejects.columns) == list(REJECT_COLUMNS)


# --- Property tests: never an unhandled exception, nothing lost ---------------------------

_cell = st.one_of(
    st.sampled_from(
        [
            "",
            "0",
            "1",
            "5",
            "-1",
            "99",
            "x",
            TASK,
            "hopper",
            "left",
            "right",
            "cant_tell",
            "not_comparable",
            "Submitted",
            "Approved",
            "Rejected",
            "W1",
            "W2",
            "A1",
            "A2",
            '[{"choice": "left"}]',
            '[{"choice": {"left": true}}]',
            "[{",
            "null",
            "1e999",
        ]
    ),
    st.text(max_size=12),
)
_header = [*HEADER, "Answer.taskAnswers"]


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    rows=st.lists(
        st.one_of(
            st.lists(_cell, min_size=len(_header), max_size=len(_header)),
            st.lists(_cell, min_size=1, max_size=len(_header) + 2),
        ),
        max_size=12,
    )
)
def test_random_rows_are_accepted_or_rejected(
    tmp_path: Path, queries: pd.DataFrame, rows: list[list[str]]
) -> None:
    p = tmp_path / "rand.csv"
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(_header)
    w.writerows(rows)
    p.write_text(buf.getvalue(), encoding="utf-8")
    res = import_answers([p], queries, TASK, "mean", published=published(queries))
    n_input = sum(1 for r in rows if r)  # csv.writer writes no field for an empty row
    assert res.n_rows == n_input
    assert len(res.answers) + len(res.rejects) == n_input
    assert set(res.labels["query_id"]) <= set(queries["query_id"])
    assert res.labels["n_answers"].sum() == len(res.answers)
    assert not res.answers.duplicated(["WorkerId", "query_id"]).any()
    assert not res.answers["AssignmentId"].duplicated().any()


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    text=st.one_of(
        st.text(max_size=300),
        st.lists(
            st.sampled_from([*_header, ",", '"', "\n", "\r", "x", "1", "left"]), max_size=60
        ).map("".join),
        st.binary(max_size=100).map(lambda b: b.decode("latin-1")),
    ),
    with_header=st.booleans(),
)
def test_random_text_never_crashes(
    tmp_path: Path, queries: pd.DataFrame, text: str, with_header: bool
) -> None:
    p = tmp_path / "rand.csv"
    body = (",".join(_header) + "\n" + text) if with_header else text
    p.write_bytes(body.encode("utf-8", "surrogatepass"))
    try:
        res = import_answers([p], queries, TASK, published=published(queries))
    except DataError as err:
        assert str(p) in str(err)
        return
    records = [r for r in csv.reader(io.StringIO(body, newline="")) if r]
    assert len(res.answers) + len(res.rejects) == res.n_rows == len(records) - 1


def test_only_answers_to_published_hits_are_accepted(tmp_path: Path, queries: pd.DataFrame) -> None:
    # The export published round 0 (queries 0-2) of a table whose round 1 holds queries 3-5.
    queries = queries.assign(round=[0, 0, 0, 1, 1, 1])
    hits = tmp_path / "hits"
    write_hit_input_csv(queries, "https://cdn/lunar", TASK, 0, hits / hit_input_name(0))
    record = read_published(hits)
    assert sorted(record.hits) == [0, 1, 2] and record.rounds == [0]

    def urls(q: int) -> dict[str, str]:
        return {
            "Input.video_left_url": f"https://cdn/lunar/lunar_q{q:05d}_a.mp4",
            "Input.video_right_url": f"https://cdn/lunar/lunar_q{q:05d}_b.mp4",
        }

    p = write(
        tmp_path / "b.csv",
        [
            row(0, **urls(0)),
            row(1, **urls(1)),
            row(4, **urls(4)),  # a batch of round 1, which was never exported
            row(2, **{**urls(2), "Input.video_left_url": "https://cdn/hopper/hopper_q00002_a.mp4"}),
            row(2, worker="W2", **urls(1)),  # an edited CSV: query 2 with query 1's clips
        ],
    )
    res = import_answers([p], queries, TASK, published=record)
    assert res.answers["query_id"].tolist() == [0, 1]
    published_at = f"{hits / 'round0.csv'} line 4"
    assert res.rejects["reason"].tolist() == [
        f"query 4 was not published in rounds [0] of {hits}",
        "Input.video_left_url 'https://cdn/hopper/hopper_q00002_a.mp4' is not the published "
        f"({published_at}) 'https://cdn/lunar/lunar_q00002_a.mp4'",
        "Input.video_left_url 'https://cdn/lunar/lunar_q00001_a.mp4' is not the published "
        f"({published_at}) 'https://cdn/lunar/lunar_q00002_a.mp4'",
    ]
    # a batch without the clip columns cannot be matched with what was shown
    bare = [c for c in HEADER if c not in ("Input.video_left_url", "Input.video_right_url")]
    res = import_answers(
        [write(tmp_path / "bare.csv", [row(0)], bare)], queries, TASK, published=record
    )
    assert res.answers.empty
    assert res.rejects["reason"].iloc[0].startswith("no column Input.video_left_url")
    # nothing exported at all: every answer is rejected, and says so
    res = import_answers([p], queries, TASK, published=read_published(tmp_path / "none"))
    assert res.answers.empty and len(res.rejects) == res.n_rows == 5
    assert set(res.rejects["reason"]) == {
        f"{tmp_path / 'none'} holds no HIT input CSV (round<r>.csv): nothing was published"
    }


def test_a_published_record_that_is_not_an_export_is_an_error(tmp_path: Path) -> None:
    hits = tmp_path / "hits"
    hits.mkdir()
    (hits / "hit_template.html").write_text("<p>not read</p>")
    (hits / "round0.csv").write_text("query_id,task\n0,lunar\n")
    with pytest.raises(DataError, match="is not the HIT input columns"):
        read_published(hits)
    (hits / "round0.csv").write_text("query_id,task,video_left_url,video_right_url\n0,lunar,a,b\n")
    (hits / "round1.csv").write_text("query_id,task,video_left_url,video_right_url\n0,lunar,c,d\n")
    with pytest.raises(DataError, match=r"query 0 is also in .*round0\.csv line 2"):
        read_published(hits)


def test_superseded_rows_name_the_rule_that_decided(tmp_path: Path, queries: pd.DataFrame) -> None:
    # The new download holds the assignment twice: Submitted, then Rejected a day later. An older
    # copy elsewhere says Approved at the same time as the rejection; its file is older.
    base = row(0, worker="W1", SubmitTime="Wed Jan 15 10:12:02 PST 2025")
    old = write(
        tmp_path / "a_old.csv",
        [dict(base, AssignmentStatus="Approved", ApprovalTime="Thu Jan 16 09:00:00 PST 2025")],
        TIMED,
    )
    new = write(
        tmp_path / "b_new.csv",
        [
            base,
            dict(base, AssignmentStatus="Rejected", RejectionTime="Thu Jan 16 09:00:00 PST 2025"),
        ],
        TIMED,
    )
    set_mtime(old, 1e6)
    set_mtime(new, 2e6)
    res = import_answers(answer_files(tmp_path), queries, TASK, published=published(queries))
    rej = res.rejects.set_index(["file", "row"])["reason"]
    assert "rejected on MTurk" in rej[(str(new), 3)]
    # the same file's Submitted row lost on its time, not on a file's modification time
    assert rej[(str(new), 2)] == (
        f"superseded by {new} line 3 (AssignmentStatus 'Rejected'; its RejectionTime "
        "2025-01-16T09:00:00-08:00 is later than this row's SubmitTime 2025-01-15T10:12:02-08:00)"
    )
    assert rej[(str(old), 2)] == (
        f"superseded by {new} line 3 (AssignmentStatus 'Rejected'; both rows' latest time is "
        "2025-01-16T09:00:00-08:00; its file was modified after this row's file)"
    )
    assert len(res.answers) + len(res.rejects) == res.n_rows == 3
