"""Realistic synthetic teachers (B-Pref, Lee et al. 2021): the oracle, with people's failings.

Each teacher answers from R_H = R_beta + w * R_p summed over a segment's real steps, as
the paper's synthetic oracle does (:meth:`Teacher.oracle`), and adds B-Pref's irrationalities (its
``get_label``): it skips pairs whose better segment returns less than ``skip_threshold``
(answer (0, 0)), calls pairs equal whose returns differ by less than ``equal_threshold``
(0.5, 0.5), weighs step k of an H-step segment by gamma^(H-1-k) when it decides (myopic), chooses
a with probability sigmoid(beta * (R(a) - R(b))) on those discounted returns (stochastic; beta
None: always the higher one), and flips a strict answer with probability ``mistake``. B-Pref sets
the thresholds as a fraction of a return scale, :func:`return_margin`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prefpipe.data import DataError, Rollouts, Segments
from prefpipe.human.answers import NOT_COMPARABLE, PREFER_A, PREFER_B, TIE
from prefpipe.tasks import Task


def return_margin(rollouts: Rollouts, task: Task, preference_weight: float, k: int) -> float:
    """B-Pref's margin: the mean episode R_H return x ``k`` / the mean episode length, i.e. what
    a segment of ``k`` steps of these rollouts returns on average.

    Raises:
        DataError: no episodes, or a return that is not finite.
    """
    if rollouts.n_episodes == 0:
        raise DataError("rollouts hold no episode: the teachers' return margin is undefined")
    r = rollouts.env_reward.astype(np.float64)
    if preference_weight:
        r = r + preference_weight * task.preference_reward(rollouts.features)
    returns = np.add.reduceat(r, rollouts.start) if len(r) else np.zeros(rollouts.n_episodes)
    margin = float(returns.mean() * k / rollouts.length.mean())
    if not np.isfinite(margin):
        raise DataError(f"rollouts give a teachers' return margin of {margin}: must be finite")
    return margin


@dataclass(frozen=True)
class Teacher:
    """A B-Pref simulated teacher of one task; a :class:`~prefpipe.oracle.PreferenceSource`.

    With ``beta=None, gamma=1`` and no skip it is the paper's synthetic oracle
    (:meth:`oracle`): error rate ``mistake``, tie threshold ``equal_threshold``.
    """

    task: Task
    preference_weight: float
    """w in R_H = R_beta + w * R_p."""
    beta: float | None
    """Rationality of the stochastic choice; None: perfectly rational (no random draw)."""
    gamma: float
    """Myopic discount in (0, 1]: step k of H weighs gamma^(H-1-k) when the teacher decides."""
    mistake: float
    """Probability of flipping a strict answer, in [0, 1)."""
    skip_threshold: float
    """Skip (answer (0, 0)) when max(R(a), R(b)) < this; -inf: never."""
    equal_threshold: float
    """Answer (0.5, 0.5) when |R(a) - R(b)| < this (undiscounted returns, as in B-Pref)."""
    name: str = "teacher"

    def __post_init__(self) -> None:
        bad = [
            ("beta", self.beta, self.beta is None or self.beta > 0, "> 0 or None"),
            ("gamma", self.gamma, 0 < self.gamma <= 1, "in (0, 1]"),
            ("mistake", self.mistake, 0 <= self.mistake < 1, "in [0, 1)"),
            ("equal_threshold", self.equal_threshold, self.equal_threshold >= 0, ">= 0"),
            ("skip_threshold", self.skip_threshold, not np.isnan(self.skip_threshold), "a number"),
        ]
        for field, value, ok, want in bad:
            if not ok:
                raise ValueError(f"teacher {self.name}: {field} = {value!r}: must be {want}")

    @classmethod
    def oracle(
        cls,
        task: Task,
        preference_weight: float,
        error_rate: float = 0.0,
        tie_threshold: float = 0.0,
        name: str = "oracle",
    ) -> Teacher:
        """The synthetic oracle (paper Sec. V-A): prefers the higher summed R_beta +
        preference_weight * R_p, ties within ``tie_threshold``, flips a strict answer with
        probability ``error_rate``, never skips. Weight 0 and error 0: the baseline's
        heuristic on R_beta."""
        return cls(
            task,
            preference_weight=preference_weight,
            beta=None,
            gamma=1.0,
            mistake=error_rate,
            skip_threshold=float("-inf"),
            equal_threshold=tie_threshold,
            name=name,
        )

    def step_rewards(self, seg: Segments) -> np.ndarray:
        """R_H per step, zero on absorbing steps, ``[Q, k]``."""
        r = seg.env_reward
        if self.preference_weight:
            r = r + self.preference_weight * self.task.preference_reward(seg.features) * seg.mask
        return r

    def returns(self, seg: Segments) -> np.ndarray:
        """R_H summed over each segment's real steps, ``[Q]``."""
        return self.step_rewards(seg).sum(axis=1)

    def discounted_returns(self, seg: Segments) -> np.ndarray:
        """R_H with step k of H weighted gamma^(H-1-k): the recent steps count most, ``[Q]``."""
        r = self.step_rewards(seg)
        if self.gamma == 1:
            return r.sum(axis=1)
        h = r.shape[1]
        return (r * self.gamma ** np.arange(h - 1, -1, -1, dtype=np.float64)).sum(axis=1)

    def label(self, seg_a: Segments, seg_b: Segments, rng: np.random.Generator) -> np.ndarray:
        sum_a, sum_b = self.returns(seg_a), self.returns(seg_b)
        diff = self.discounted_returns(seg_a) - self.discounted_returns(seg_b)
        if self.beta is None:
            prefer_a = diff > 0
        else:  # sigmoid(beta * diff), written to stay finite for any diff
            p_a = 0.5 * (1.0 + np.tanh(0.5 * self.beta * diff))
            prefer_a = rng.random(len(diff)) < p_a
        labels = np.where(prefer_a[:, None], PREFER_A, PREFER_B).astype(np.float32)
        labels[np.abs(sum_a - sum_b) < self.equal_threshold] = TIE
        flip = (rng.random(len(diff)) < self.mistake) & (labels[:, 0] != 0.5)
        labels[flip] = labels[flip][:, ::-1]
        labels[np.maximum(sum_a, sum_b) < self.skip_threshold] = NOT_COMPARABLE
        return labels


def label_shares(labels: np.ndarray, reference: np.ndarray) -> dict[str, float | int | None]:
    """How a teacher's labels ``[Q, 2]`` answer, against ``reference`` (the error-free R_H
    heuristic) on the same queries: shares of all queries answered, skipped (0, 0) and tied,
    ``agreement`` (same answer, on the queries both answer strictly; None without any) and
    ``flipped_share`` (the opposite strict answer, of the reference's strict answers)."""
    if labels.shape != reference.shape:
        raise ValueError(f"labels {labels.shape} and reference {reference.shape} differ in shape")
    n = max(len(labels), 1)
    skipped = (labels == 0).all(axis=1)
    tie = labels[:, 0] == 0.5
    strict, ref_strict = ~skipped & ~tie, (reference[:, 0] != 0.5) & (reference != 0).any(axis=1)
    both = strict & ref_strict
    same = both & (labels[:, 0] == reference[:, 0])
    return {
        "answered_share": float((~skipped).sum() / n),
        "skipped_share": float(skipped.sum() / n),
        "tie_share": float(tie.sum() / n),
        "strict_both": int(both.sum()),
        "agreement": float(same.sum() / both.sum()) if both.any() else None,
        "flipped_share": float((both & ~same).sum() / max(int(ref_strict.sum()), 1)),
    }
