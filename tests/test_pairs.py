"""Which windows become queries: endings on purpose, same-time pairs, disputed pairs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from prefpipe.data import Rollouts
from prefpipe.pairs import (
    make_queries,
    most_disputed,
    pair_disagreement,
    query_segments,
    sample_segments,
    segment_windows,
)
from prefpipe.reward_model import RewardEnsemble
from tests.conftest import make_rollouts


def _holds_end(r: Rollouts, ep: np.ndarray, st: np.ndarray, k: int) -> np.ndarray:
    last = r.length[ep] - 1
    return r.terminated[ep] & (st <= last) & (st + k > last)


@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.7])
def test_end_fraction_draws_that_share_from_windows_holding_an_ending(fraction: float) -> None:
    r = make_rollouts(
        np.random.default_rng(0), lengths=(200, 150, 180), terminated=(True, False, True)
    )
    k = 10
    eps, starts = segment_windows(r, k)
    base = _holds_end(r, eps, starts, k).mean()  # what uniform draws give
    ep, st = sample_segments(r, k, 20_000, np.random.default_rng(1), fraction)
    share = _holds_end(r, ep, st, k).mean()
    assert share == pytest.approx(fraction + (1 - fraction) * base, abs=0.015)


def test_end_fraction_zero_draws_exactly_what_uniform_draws() -> None:
    r = make_rollouts(np.random.default_rng(0))
    a = make_queries(r, 5, 50, 2, np.random.default_rng(3))
    b = make_queries(r, 5, 50, 2, np.random.default_rng(3), 0, 0.0, "uniform")
    assert a.equals(b)


def test_same_time_pairs_start_together_in_other_episodes() -> None:
    r = make_rollouts(
        np.random.default_rng(0), lengths=(40, 35, 50), terminated=(True, True, False)
    )
    q = make_queries(r, 5, 200, 1, np.random.default_rng(0), pairing="same_time")
    assert (q["start_a"] == q["start_b"]).mean() > 0.9
    same = q["start_a"] == q["start_b"]
    assert (q.loc[same, "episode_a"] != q.loc[same, "episode_b"]).all()
    query_segments(r, q, 5)  # every pair is a valid pair of windows


def test_the_most_disputed_pairs_are_those_the_members_disagree_on() -> None:
    r = make_rollouts(np.random.default_rng(0))
    q = make_queries(r, 5, 40, 1, np.random.default_rng(0))
    a, b = query_segments(r, q, 5)
    model = RewardEnsemble(r.input_dim, (8,), 4, seed=0)
    spread = pair_disagreement(model, a, b)
    assert spread.shape == (40,) and (spread >= 0).all() and spread.max() > 0
    keep = most_disputed(model, a, b, 5)
    assert len(keep) == 5 and list(keep) == sorted(keep)
    assert spread[keep].min() >= np.sort(spread)[-5] - 1e-12
    with torch.no_grad():
        for p in model.parameters():
            p.zero_()
    assert np.allclose(pair_disagreement(model, a, b), 0)  # identical members: no dispute


def test_episode_uniform_draws_every_episode_equally_often() -> None:
    r = make_rollouts(
        np.random.default_rng(0), lengths=(300, 30, 40), terminated=(True, False, True)
    )
    ep, _ = sample_segments(r, 10, 30_000, np.random.default_rng(2), episode_uniform=True)
    np.testing.assert_allclose(np.bincount(ep, minlength=3) / len(ep), [1 / 3] * 3, atol=0.01)
    ep, _ = sample_segments(r, 10, 30_000, np.random.default_rng(2))  # window-uniform: long wins
    assert np.bincount(ep, minlength=3)[0] / len(ep) > 0.8
