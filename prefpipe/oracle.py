"""Preference sources: anything that answers pairs of segments with labels zeta.

The synthetic oracle answers from a known reward: R_beta (the env reward) alone for the baseline's
0%-error heuristic, or R_H = R_beta + w * R_p for simulated people, with a share of its strict
answers flipped (paper Sec. V-A: 10%). The simulated people the label stage and the sweep use
are :class:`prefpipe.teachers.Teacher` (B-Pref). Human answers come in through
:mod:`prefpipe.human.mturk`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from prefpipe.data import Segments
from prefpipe.human.answers import PREFER_A, PREFER_B, TIE
from prefpipe.tasks import Task


class PreferenceSource(Protocol):
    """Answers pairs of segments with labels ``[Q, 2]``."""

    def label(self, seg_a: Segments, seg_b: Segments, rng: np.random.Generator) -> np.ndarray: ...


@dataclass(frozen=True)
class SyntheticOracle:
    """Prefers the segment with the higher summed R_beta + preference_weight * R_p.

    Answers (0.5, 0.5) when the sums differ by less than ``tie_threshold``; flips each strict
    answer with probability ``error_rate``. Absorbing steps count zero. It never answers
    (0, 0): every pair of segments of one task is comparable for it.
    """

    task: Task
    preference_weight: float
    error_rate: float = 0.0
    tie_threshold: float = 0.0

    def returns(self, seg: Segments) -> np.ndarray:
        """R_H (or R_beta with weight 0) summed over each segment's real steps, ``[Q]``."""
        r = seg.env_reward
        if self.preference_weight:
            r = r + self.preference_weight * self.task.preference_reward(seg.features) * seg.mask
        return r.sum(axis=1)

    def label(self, seg_a: Segments, seg_b: Segments, rng: np.random.Generator) -> np.ndarray:
        diff = self.returns(seg_a) - self.returns(seg_b)
        labels = np.where((diff > 0)[:, None], PREFER_A, PREFER_B).astype(np.float32)
        labels[np.abs(diff) < self.tie_threshold] = TIE
        flip = (rng.random(len(diff)) < self.error_rate) & (labels[:, 0] != 0.5)
        labels[flip] = labels[flip][:, ::-1]
        return labels
