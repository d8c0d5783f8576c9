"""Segment pairs: which windows of the rollouts become queries, and how they are paired.

Uniform pairs of uniformly random windows are the paper's queries. Two options make the labels
say what uniform windows rarely do (measured on LunarLander: about 1% of uniform windows hold a
crash and 3% a landing, so a reward fitted on them cannot tell the two endings apart):
``end_fraction`` draws that share of windows from those that hold a terminated episode's last
step, and ``pairing="same_time"`` pairs each window with one of another episode at the same
step, so both show the same phase of the task. For online queries, ``selection`` picks which of
``candidates`` times as many random pairs get labelled: those the reward ensemble's members
disagree on most (``disagreement``, Christiano et al. 2017) or whose ensemble-mean preference is
most uncertain (``entropy``, B-Pref's entropy sampling). A labeller sees segments only; none of
this uses the true reward.

``tail_fraction`` makes that share of the queries pit a *tail window* (start = the episode's
length: every step absorbing, the terminated episode's final state held still) against a window
with real steps of another episode at the same step. Windows that hold a real step pin the
absorbing state's reward only next to the ending's own steps, which can carry the ending's value
just as well; PPO, though, counts the absorbing reward once per step left to the time limit
(:mod:`prefpipe.data`). A tail window asks directly "ended here, or still going like this?"
(measured need: research/experiments/check5-literature-2026-12-22.md). It uses the termination
time and final observation only, which a labeller also sees (a clip of the final state).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pandas as pd
import torch

from prefpipe.data import DataError, Rollouts, Segments
from prefpipe.reward_model import RewardEnsemble, segment_returns

Pairing = Literal["uniform", "same_time"]
Selection = Literal["uniform", "disagreement", "entropy"]


def segment_windows(rollouts: Rollouts, k: int) -> tuple[np.ndarray, np.ndarray]:
    """All k-step windows of all episodes, as ``(episode, start)`` arrays.

    A window lies inside its episode, or, for a terminated episode, may run past its end into
    absorbing steps as long as it holds at least one real step. Truncated episodes (time limit)
    only give windows inside them, since the episode did not really end there.
    """
    eps, starts = [], []
    for e in range(rollouts.n_episodes):
        length = int(rollouts.length[e])
        n = length if rollouts.terminated[e] else length - k + 1
        if n > 0:
            eps.append(np.full(n, e, dtype=np.int64))
            starts.append(np.arange(n, dtype=np.int64))
    if not eps:
        raise DataError(f"no episode holds a window of {k} steps; lower segment_length")
    return np.concatenate(eps), np.concatenate(starts)


def tail_windows(rollouts: Rollouts) -> np.ndarray:
    """The terminated episodes, whose tail window ``(e, length[e])`` is wholly absorbing."""
    return np.flatnonzero(rollouts.terminated).astype(np.int64)


def sample_segments(
    rollouts: Rollouts,
    k: int,
    n: int,
    rng: np.random.Generator,
    end_fraction: float = 0.0,
    episode_uniform: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` windows drawn at random (with replacement) from :func:`segment_windows`: uniformly,
    or (``episode_uniform``) each episode equally likely and then a window in it, so that short
    episodes (crashes) weigh as much as long ones; with ``end_fraction`` > 0, that share of them
    (in expectation) from the windows that hold a terminated episode's last step."""
    eps, starts = segment_windows(rollouts, k)
    if episode_uniform:
        w = 1.0 / np.bincount(eps, minlength=rollouts.n_episodes).astype(np.float64)[eps]
        pick = rng.choice(len(eps), size=n, p=w / w.sum())
    else:
        pick = rng.integers(0, len(eps), size=n)
    if end_fraction > 0:
        last = rollouts.length[eps] - 1
        ends = np.flatnonzero(rollouts.terminated[eps] & (starts <= last) & (starts + k > last))
        if len(ends):
            swap = rng.random(n) < end_fraction
            pick[swap] = ends[rng.integers(0, len(ends), size=int(swap.sum()))]
    return eps[pick], starts[pick]


def make_queries(
    rollouts: Rollouts,
    k: int,
    n_queries: int,
    rounds: int,
    rng: np.random.Generator,
    first_id: int = 0,
    end_fraction: float = 0.0,
    pairing: Pairing = "uniform",
    episode_uniform: bool = False,
    tail_fraction: float = 0.0,
) -> pd.DataFrame:
    """Pairs of random segments (:func:`sample_segments`), numbered and split into rounds; with
    ``tail_fraction`` > 0, that share of them (in expectation) a tail window against a live one
    (:func:`_tail_pairs`).

    Returns:
        A table with columns query_id, round, episode_a, start_a, episode_b, start_b.
    """
    ep, st = sample_segments(rollouts, k, 2 * n_queries, rng, end_fraction, episode_uniform)
    if pairing == "same_time":
        ep, st = _pair_same_time(rollouts, k, ep, st, rng)
    if tail_fraction > 0:  # draws nothing when 0: the same queries as without the option
        ep, st = _tail_pairs(rollouts, k, ep, st, tail_fraction, rng)
    ids = np.arange(first_id, first_id + n_queries, dtype=np.int64)
    return pd.DataFrame(
        {
            "query_id": ids,
            "round": (np.arange(n_queries) * rounds // n_queries).astype(np.int64),
            "episode_a": ep[0::2],
            "start_a": st[0::2],
            "episode_b": ep[1::2],
            "start_b": st[1::2],
        }
    )


def query_segments(rollouts: Rollouts, queries: pd.DataFrame, k: int) -> tuple[Segments, Segments]:
    """The two segments of every query, in table order.

    Raises:
        DataError: naming the first query whose segment lies outside the rollouts.
    """
    for side in ("a", "b"):
        ep = queries[f"episode_{side}"].to_numpy()
        st = queries[f"start_{side}"].to_numpy()
        ok = (ep >= 0) & (ep < rollouts.n_episodes)
        ok[ok] &= (st[ok] >= 0) & (st[ok] < rollouts.length[ep[ok]] + rollouts.terminated[ep[ok]])
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            raise DataError(
                f"query {queries['query_id'].iloc[i]}: episode_{side} = {ep[i]}, start_{side} = "
                f"{st[i]} lies outside the rollouts ({rollouts.n_episodes} episodes; a start may "
                "equal the length only for a terminated episode, its tail window)"
            )
    return (
        Segments.gather(
            rollouts, queries["episode_a"].to_numpy(), queries["start_a"].to_numpy(), k
        ),
        Segments.gather(
            rollouts, queries["episode_b"].to_numpy(), queries["start_b"].to_numpy(), k
        ),
    )


class _WindowsAt:
    """The windows of :func:`segment_windows`, looked up by start step: both same-step pairings
    (:func:`_pair_same_time`, :func:`_tail_pairs`) draw a partner from these."""

    def __init__(self, rollouts: Rollouts, k: int):
        self.eps, self.starts = segment_windows(rollouts, k)
        self.order = np.lexsort((self.eps, self.starts))
        self.sorted_starts = self.starts[self.order]

    def at(self, t: int, not_episode: int) -> np.ndarray:
        """Indices of the windows starting at step ``t`` of episodes other than ``not_episode``."""
        lo = np.searchsorted(self.sorted_starts, t, "left")
        hi = np.searchsorted(self.sorted_starts, t, "right")
        cand = self.order[lo:hi]
        return cand[self.eps[cand] != not_episode]


def _tail_pairs(
    rollouts: Rollouts,
    k: int,
    ep: np.ndarray,
    st: np.ndarray,
    tail_fraction: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Turns a ``tail_fraction`` share of the pairs (``ep``, ``st`` interleaved a, b) into a
    tail window of a terminated episode (each equally likely) against a window with real steps
    of another episode starting at that episode's length (or, where none reaches that step, a
    window with real steps of another episode); the tail goes on side a or b at random."""
    ended = tail_windows(rollouts)
    if len(ended) == 0:
        return ep, st
    ep, st = ep.copy(), st.copy()
    windows = _WindowsAt(rollouts, k)
    for q in np.flatnonzero(rng.random(len(ep) // 2) < tail_fraction):
        e = int(ended[rng.integers(0, len(ended))])
        t = int(rollouts.length[e])
        cand = windows.at(t, e)
        if len(cand) == 0:
            cand = np.flatnonzero(windows.eps != e)
        if len(cand) == 0:
            continue  # a single episode: nothing to compare its end with
        w = int(cand[rng.integers(0, len(cand))])
        tail_side = int(rng.integers(0, 2))
        ep[2 * q + tail_side], st[2 * q + tail_side] = e, t
        ep[2 * q + 1 - tail_side], st[2 * q + 1 - tail_side] = windows.eps[w], windows.starts[w]
    return ep, st


def _pair_same_time(
    rollouts: Rollouts, k: int, ep: np.ndarray, st: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Re-draws each query's second window from another episode at the first one's start step
    (the same phase of the task); where no other episode has a window there, the first draw
    stays."""
    ep, st = ep.copy(), st.copy()
    windows = _WindowsAt(rollouts, k)
    for i in range(1, len(ep), 2):
        t = st[i - 1]
        cand = windows.eps[windows.at(t, ep[i - 1])]
        if len(cand):
            ep[i], st[i] = cand[rng.integers(0, len(cand))], t
    return ep, st


def pair_scores(
    model: RewardEnsemble, a: Segments, b: Segments, selection: Selection
) -> np.ndarray:
    """``[Q]``: how much labelling each pair is worth to ``model``.

    ``disagreement``: the std over ensemble members of the Bradley-Terry p(a > b).
    ``entropy``: the binary entropy (nats) of the members' mean p(a > b).
    """
    if selection == "uniform":
        raise ValueError("uniform selection scores no pair")
    with torch.no_grad():
        diff = segment_returns(model, a, members=True) - segment_returns(model, b, members=True)
        p = torch.sigmoid(diff)
        if selection == "disagreement":
            return p.std(dim=0).numpy()
        m = p.mean(dim=0).clamp(1e-7, 1 - 1e-7)
        return (-(m * m.log() + (1 - m) * (1 - m).log())).numpy()


def select_pairs(
    model: RewardEnsemble, a: Segments, b: Segments, n: int, selection: Selection
) -> np.ndarray:
    """Indices (in order) of the ``n`` pairs with the highest :func:`pair_scores`."""
    return np.sort(np.argsort(-pair_scores(model, a, b, selection), kind="stable")[:n])


def take(seg: Segments, idx: np.ndarray) -> Segments:
    """The segments at ``idx``."""
    return Segments(seg.obs_act[idx], seg.mask[idx], seg.env_reward[idx], seg.features[idx])
