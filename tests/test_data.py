from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from prefpipe.data import DataError, Rollouts, Segments
from prefpipe.pairs import make_queries, segment_windows
from prefpipe.tables import join_labels
from tests.conftest import make_rollouts


def test_windows_cross_the_end_only_of_terminated_episodes(rollouts: Rollouts) -> None:
    eps, starts = segment_windows(rollouts, k=10)
    # episode 0 (30 steps, terminated): starts 0..29; 1 (12, truncated): 0..2; 2 (25, term.): 0..24
    assert np.bincount(eps).tolist() == [30, 3, 25]
    assert starts[eps == 1].max() == 2
    assert starts[eps == 0].max() == 29


def test_no_window_fits_is_a_clear_error() -> None:
    r = make_rollouts(np.random.default_rng(0), lengths=(5,), terminated=(False,))
    with pytest.raises(DataError, match="lower segment_length"):
        segment_windows(r, k=10)


def test_gather_masks_absorbing_steps(rollouts: Rollouts) -> None:
    seg = Segments.gather(rollouts, np.array([0, 0]), np.array([0, 25]), k=10)
    assert seg.mask[0].tolist() == [1] * 10
    assert seg.mask[1].tolist() == [1] * 5 + [0] * 5
    assert np.all(seg.env_reward[1, 5:] == 0) and np.all(seg.features[1, 5:] == 0)
    # real steps: observation, action, flag 0; absorbing steps: terminal obs, zero action, flag 1
    np.testing.assert_array_equal(seg.obs_act[1, :5, :3], rollouts.obs[25:30])
    np.testing.assert_array_equal(seg.obs_act[1, :5, 3:5], rollouts.act[25:30])
    assert np.all(seg.obs_act[1, :5, 5] == 0) and np.all(seg.obs_act[1, 5:, 5] == 1)
    np.testing.assert_array_equal(seg.obs_act[1, 5:, :3], np.tile(rollouts.terminal_obs[0], (5, 1)))
    assert np.all(seg.obs_act[1, 5:, 3:5] == 0)


def test_queries_are_deterministic_numbered_and_in_rounds(rollouts: Rollouts) -> None:
    q1 = make_queries(rollouts, 10, 30, 3, np.random.default_rng(7))
    q2 = make_queries(rollouts, 10, 30, 3, np.random.default_rng(7))
    pd.testing.assert_frame_equal(q1, q2)
    assert q1["query_id"].tolist() == list(range(30))
    assert q1["round"].value_counts().sort_index().tolist() == [10, 10, 10]
    q3 = make_queries(rollouts, 10, 30, 3, np.random.default_rng(8))
    assert not q1.equals(q3)


def test_segment_sampling_is_uniform_over_windows(rollouts: Rollouts) -> None:
    q = make_queries(rollouts, 10, 20_000, 1, np.random.default_rng(0))
    share = pd.concat([q["episode_a"], q["episode_b"]]).value_counts(normalize=True).sort_index()
    np.testing.assert_allclose(share.to_numpy(), np.array([30, 3, 25]) / 58, atol=0.01)


def test_rollouts_roundtrip_and_corrupt_file(tmp_path, rollouts: Rollouts) -> None:
    path = tmp_path / "r.npz"
    rollouts.save(path)
    back = Rollouts.load(path)
    np.testing.assert_array_equal(back.obs, rollouts.obs)
    assert back.feature_names == rollouts.feature_names
    assert back.terminated.tolist() == [True, False, True]
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    with pytest.raises(DataError, match=r"bad.npz: not a readable rollouts npz"):
        Rollouts.load(bad)
    partial = tmp_path / "partial.npz"
    np.savez(partial, obs=rollouts.obs)
    with pytest.raises(DataError, match=r"partial.npz: rollouts npz lacks field 'act'"):
        Rollouts.load(partial)


def test_join_labels_names_file_row_and_field(tmp_path, rollouts: Rollouts) -> None:
    q = make_queries(rollouts, 10, 5, 1, np.random.default_rng(0))
    labels = pd.DataFrame(
        {
            "query_id": [0, 1, 99],
            "pref_a": [1.0, 0.5, 0.0],
            "pref_b": [0.0, 0.5, 1.0],
            "source": "oracle",
        }
    )
    with pytest.raises(DataError, match=r"labels.csv: row 4: query_id 99 is not in the queries"):
        join_labels(q, labels, tmp_path / "labels.csv")
    labels.loc[2, "query_id"] = 2
    labels.loc[1, "pref_a"] = 0.7
    with pytest.raises(DataError, match=r"row 3: pref_a/pref_b = \(0.7, 0.5\)"):
        join_labels(q, labels, tmp_path / "labels.csv")
    labels.loc[1, "pref_a"] = 0.5
    joined = join_labels(q, labels, tmp_path / "labels.csv")
    assert joined["query_id"].tolist() == [0, 1, 2]


def test_join_labels_rejects_empty_duplicate_and_non_numeric(tmp_path, rollouts: Rollouts) -> None:
    q = make_queries(rollouts, 10, 5, 1, np.random.default_rng(0))
    path = tmp_path / "labels.csv"
    empty = pd.DataFrame(columns=["query_id", "pref_a", "pref_b", "source"])
    with pytest.raises(DataError, match="holds no labels"):
        join_labels(q, empty, path)
    dup = pd.DataFrame(
        {"query_id": [0, 0], "pref_a": [1.0, 0.0], "pref_b": [0.0, 1.0], "source": "human"}
    )
    with pytest.raises(DataError, match="row 3: query_id 0 is labelled twice"):
        join_labels(q, dup, path)
    text = pd.DataFrame(
        {"query_id": [0, 1], "pref_a": [1.0, "x"], "pref_b": [0.0, 1.0], "source": "human"}
    )
    with pytest.raises(DataError, match=r"row 3: .* is not a number"):
        join_labels(q, text, path)


def test_episode_keeps_its_absorbing_state(rollouts: Rollouts) -> None:
    for e in range(rollouts.n_episodes):
        ep = rollouts.episode(e)
        np.testing.assert_array_equal(ep.terminal_obs, rollouts.terminal_obs[e])
    again = Rollouts.from_episodes(
        [rollouts.episode(e) for e in range(rollouts.n_episodes)], rollouts.feature_names
    )
    np.testing.assert_array_equal(again.terminal_obs, rollouts.terminal_obs)


def test_a_rollouts_file_with_a_field_of_the_wrong_shape_is_one_error(
    tmp_path, rollouts: Rollouts
) -> None:
    fields = {
        "obs": rollouts.obs,
        "act": rollouts.act,
        "env_reward": rollouts.env_reward,
        "features": rollouts.features[:, 0],  # 1-D
        "start": rollouts.start,
        "length": rollouts.length,
        "terminated": rollouts.terminated,
        "terminal_obs": rollouts.terminal_obs,
        "feature_names": np.array(["f0"]),
    }
    np.savez(tmp_path / "flat.npz", **fields)
    with pytest.raises(DataError, match=r"flat.npz: rollouts field features has shape \(67,\)"):
        Rollouts.load(tmp_path / "flat.npz")


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("bad", [float("nan"), 2.5, -1.0])
def test_a_hand_edited_queries_table_names_file_row_and_column(
    tmp_path, rollouts: Rollouts, suffix: str, bad: float
) -> None:
    from prefpipe.pipeline.queries import load_queries
    from prefpipe.tables import write_table

    q = make_queries(rollouts, 10, 5, 1, np.random.default_rng(0)).astype({"start_b": float})
    q.loc[3, "start_b"] = bad
    path = tmp_path / f"queries{suffix}"
    write_table(q, path)
    row = 5 if suffix == ".csv" else 4  # CSV: line 1 is the header
    with pytest.raises(DataError, match=rf"queries{suffix}: row {row}: start_b = .*whole number"):
        load_queries(path)


def test_a_query_outside_the_rollouts_is_named(rollouts: Rollouts) -> None:
    from prefpipe.pairs import query_segments

    q = make_queries(rollouts, 10, 5, 1, np.random.default_rng(0))
    q.loc[2, "episode_b"] = rollouts.n_episodes
    with pytest.raises(DataError, match=r"query 2: episode_b = 3, start_b = \d+ lies outside"):
        query_segments(rollouts, q, 10)


@pytest.mark.parametrize("field", ["obs", "act", "env_reward", "features", "terminal_obs"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_a_non_finite_value_in_rollouts_is_one_error_naming_file_and_field(
    tmp_path, rollouts: Rollouts, field: str, bad: float
) -> None:
    path = tmp_path / "r.npz"
    rollouts.save(path)
    with np.load(path) as z:
        fields = {k: z[k] for k in z.files}
    fields[field] = fields[field].copy()
    fields[field].reshape(-1)[min(7, fields[field].size - 1)] = bad
    np.savez(tmp_path / "nan.npz", **fields)
    with pytest.raises(DataError, match=rf"nan.npz: rollouts field {field}: row \d+ holds a non-"):
        Rollouts.load(tmp_path / "nan.npz")


def test_a_wrong_dtype_truncated_or_empty_rollouts_file_is_one_error(
    tmp_path, rollouts: Rollouts
) -> None:
    path = tmp_path / "r.npz"
    rollouts.save(path)
    with np.load(path) as z:
        fields = {k: z[k] for k in z.files}
    np.savez(tmp_path / "dtype.npz", **{**fields, "obs": fields["obs"].astype(str)})
    with pytest.raises(DataError, match=r"dtype.npz: rollouts field obs has dtype <U\d+: must be"):
        Rollouts.load(tmp_path / "dtype.npz")
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(DataError, match=r"cut.npz: not a readable rollouts npz"):
        Rollouts.load(tmp_path / "cut.npz")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(DataError, match=r"empty.npz: not a readable rollouts npz"):
        Rollouts.load(tmp_path / "empty.npz")


def test_a_queries_table_with_a_duplicate_id_names_the_row(tmp_path, rollouts: Rollouts) -> None:
    from prefpipe.pipeline.queries import load_queries
    from prefpipe.tables import write_table

    q = make_queries(rollouts, 10, 5, 1, np.random.default_rng(0))
    q.loc[3, "query_id"] = q.loc[1, "query_id"]
    write_table(q, tmp_path / "q.csv")
    with pytest.raises(DataError, match=r"q.csv: row 5: query_id = 1: appears more than once"):
        load_queries(tmp_path / "q.csv")
