"""Human-vs-oracle agreement and the paper's Z-test (Sec. V-C)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from prefpipe.data import DataError
from prefpipe.human.agreement import (
    agreement_metrics,
    agreement_ztest,
    inter_annotator,
    summarize,
    worker_agreement,
)
from prefpipe.human.answers import label_category

LEFT, RIGHT, TIE, NONE = (1.0, 0.0), (0.0, 1.0), (0.5, 0.5), (0.0, 0.0)


def labels(prefs: list[tuple[float, float]], first_id: int = 0) -> pd.DataFrame:
    a, b = zip(*prefs, strict=True) if prefs else ((), ())
    return pd.DataFrame(
        {"query_id": range(first_id, first_id + len(prefs)), "pref_a": a, "pref_b": b}
    )


def test_paper_check_value() -> None:
    z, p = agreement_ztest(273, 400, 0.9)
    assert round(z, 3) == -9.345
    assert p < 0.001


@settings(deadline=None)  # statsmodels' first call can pass 200 ms on a loaded machine
@given(
    n=st.integers(1, 2000),
    frac=st.floats(0.01, 0.99),
    p0=st.floats(0.05, 0.95),
)
def test_ztest_matches_closed_form(n: int, frac: float, p0: float) -> None:
    count = round(frac * n)
    assume(0 < count < n)  # z is infinite at 0 and n (zero sample variance)
    z, p = agreement_ztest(count, n, p0)
    ph = count / n
    z_ref = (ph - p0) / math.sqrt(ph * (1 - ph) / n)
    assert z == pytest.approx(z_ref, rel=1e-9, abs=1e-9)
    assert p == pytest.approx(0.5 * math.erfc(-z_ref / math.sqrt(2)), rel=1e-6, abs=1e-12)


def test_ztest_refuses_bad_input() -> None:
    with pytest.raises(ValueError):
        agreement_ztest(5, 0, 0.9)
    with pytest.raises(ValueError):
        agreement_ztest(5, 4, 0.9)
    with pytest.raises(ValueError):
        agreement_ztest(1, 4, 1.0)


def test_paper_counts_end_to_end() -> None:
    # 400 queries: 273 agree, 127 disagree of which 34 are indecisive (paper, Sec. V-C).
    oracle = labels([LEFT] * 400)
    human = labels([LEFT] * 273 + [RIGHT] * 93 + [TIE] * 30 + [NONE] * 4)
    m = agreement_metrics(human, oracle, error_rate=0.1)
    assert (m["n"], m["agree"], m["disagree"]) == (400, 273, 127)
    assert (m["indecisive"], m["cant_tell"], m["not_comparable"]) == (34, 30, 4)
    assert m["agreement_rate"] == pytest.approx(0.6825)
    assert m["p0"] == pytest.approx(0.9)
    assert round(m["z"], 3) == -9.345
    assert m["p_value"] < 1e-3
    assert m["ztest"]["prop_var"] is False
    assert "273/400 agree" in summarize(m)


def test_indecisive_counts_as_disagreement_even_against_an_oracle_tie() -> None:
    oracle = labels([TIE, TIE, LEFT, RIGHT])
    human = labels([TIE, LEFT, LEFT, LEFT])
    m = agreement_metrics(human, oracle, error_rate=0.1)
    assert m["agree"] == 1  # only query 2
    assert m["indecisive"] == 1
    assert m["disagree"] == 3


def test_soft_labels_are_categorized() -> None:
    assert label_category(2 / 3, 1 / 3) == "left"
    assert label_category(0.25, 0.75) == "right"
    assert label_category(0.5, 0.5) == "cant_tell"
    assert label_category(0.0, 0.0) == "not_comparable"


def test_only_common_queries_are_compared() -> None:
    oracle = labels([LEFT, LEFT])
    human = labels([LEFT, RIGHT, LEFT])  # query 2 has no oracle label
    m = agreement_metrics(human, oracle, error_rate=0.1)
    assert m["n"] == 2 and m["n_human_only"] == 1


def test_degenerate_cases_give_json_safe_values() -> None:
    oracle = labels([LEFT] * 5)
    m = agreement_metrics(labels([LEFT] * 5), oracle, error_rate=0.1)
    assert m["agree"] == 5 and m["z"] is None  # zero sample variance: z = +inf -> None
    assert m["p_value"] == pytest.approx(1.0)
    m0 = agreement_metrics(labels([LEFT] * 5), oracle, error_rate=0.0)
    assert m0["z"] is None and m0["p_value"] is None
    with pytest.raises(DataError, match="no query"):
        agreement_metrics(labels([LEFT], first_id=10), oracle, error_rate=0.1)
    with pytest.raises(DataError, match="more than once"):
        agreement_metrics(pd.concat([labels([LEFT]), labels([LEFT])]), oracle, error_rate=0.1)


def answers_table(rows: list[tuple[str, int, tuple[float, float]]]) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "WorkerId": [w for w, _, _ in rows],
            "query_id": [q for _, q, _ in rows],
            "pref_a": [p[0] for _, _, p in rows],
            "pref_b": [p[1] for _, _, p in rows],
        }
    )


def test_fleiss_kappa_hand_computed() -> None:
    # 3 queries x 2 raters, categories left/right:
    #   q0: left, left  -> P_0 = 1;  q1: right, right -> P_1 = 1;  q2: left, right -> P_2 = 0
    #   P_bar = 2/3; p_left = p_right = 1/2, P_e = 1/2; kappa = (2/3 - 1/2) / (1 - 1/2) = 1/3
    ans = answers_table(
        [
            ("A", 0, LEFT),
            ("B", 0, LEFT),
            ("A", 1, RIGHT),
            ("B", 1, RIGHT),
            ("A", 2, LEFT),
            ("B", 2, RIGHT),
            ("A", 3, LEFT),  # one answer only: not used
        ]
    )
    ia = inter_annotator(ans)
    assert ia["n_queries"] == 3 and ia["raters_per_query"] == 2
    assert ia["fleiss_kappa"] == pytest.approx(1 / 3)


def test_fleiss_kappa_uses_first_m_answers_and_handles_no_overlap() -> None:
    ans = answers_table(
        [
            ("A", 0, LEFT),
            ("B", 0, LEFT),
            ("C", 0, RIGHT),
            ("A", 1, RIGHT),
            ("B", 1, RIGHT),
            ("A", 2, LEFT),
            ("B", 2, RIGHT),
        ]
    )
    ia = inter_annotator(ans)  # m = 2; query 0 contributes its first two answers (left, left)
    assert ia["raters_per_query"] == 2 and ia["n_queries"] == 3
    assert ia["fleiss_kappa"] == pytest.approx(1 / 3)
    assert inter_annotator(answers_table([("A", 0, LEFT), ("A", 1, RIGHT)]))["fleiss_kappa"] is None
    same = answers_table([("A", 0, LEFT), ("B", 0, LEFT)])
    assert inter_annotator(same)["fleiss_kappa"] is None  # one category only: undefined


def test_per_worker_agreement() -> None:
    oracle = labels([LEFT, RIGHT, LEFT])
    ans = answers_table(
        [("A", 0, LEFT), ("A", 1, RIGHT), ("A", 2, TIE), ("B", 0, RIGHT), ("B", 2, LEFT)]
    )
    per = {w["worker"]: w for w in worker_agreement(ans, oracle)}
    assert (per["A"]["n"], per["A"]["agree"], per["A"]["indecisive"]) == (3, 2, 1)
    assert (per["B"]["n"], per["B"]["agree"]) == (2, 1)
    assert per["A"]["agreement_rate"] == pytest.approx(2 / 3)
    m = agreement_metrics(labels([LEFT, RIGHT, LEFT]), oracle, 0.1, answers=ans)
    assert [w["worker"] for w in m["per_worker"]] == ["A", "B"]
    assert m["inter_annotator"]["n_queries"] == 2
    assert np.isfinite(m["inter_annotator"]["fleiss_kappa"])
