"""Preference sources: anything that answers pairs of segments with labels zeta.

Synthetic ones are :class:`prefpipe.teachers.Teacher`: the paper's oracle on a known reward
(:meth:`~prefpipe.teachers.Teacher.oracle`: R_beta alone for the baseline's 0%-error heuristic,
or R_H = R_beta + w * R_p with 10% of strict answers flipped, paper Sec. V-A) and B-Pref's
simulated teachers. Human answers come in through :mod:`prefpipe.human.mturk`.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from prefpipe.data import Segments


class PreferenceSource(Protocol):
    """Answers pairs of segments with labels ``[Q, 2]``."""

    def label(self, seg_a: Segments, seg_b: Segments, rng: np.random.Generator) -> np.ndarray: ...
