"""Learning-curve rows and their summary, as the training stages write them."""

from __future__ import annotations

import numpy as np

CURVE_KEYS = ("step", "env_return", "oracle_return", "metric", "length", "queries")
"""``queries``: labelled queries held by the reward learner while the episode ran."""


def curve_rows(curve: list[dict[str, float]]) -> list[dict[str, float]]:
    """One row per finished training episode, the columns of the stage's plot TSV."""
    return [{k: c[k] for k in CURVE_KEYS} for c in curve]


def tail_stats(
    curve: list[dict[str, float]],
    n: int = 50,
    keys: tuple[str, ...] = ("env_return", "metric", "length"),
) -> dict[str, float]:
    """Means of ``keys`` over the last ``n`` training episodes."""
    tail = curve[-n:]
    if not tail:
        return {}
    return {f"last{n}_{k}": float(np.mean([c[k] for c in tail])) for k in keys}
