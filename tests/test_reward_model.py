from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from prefpipe.data import DataError, Segments
from prefpipe.reward_model import (
    RewardEnsemble,
    bradley_terry_loss,
    distinct_step_returns,
    fit_reward_model,
    preference_accuracy,
    preference_logits,
    segment_returns,
    step_weights,
)
from tests.conftest import smoke_reward_model_config

finite = st.floats(-50, 50, allow_nan=False)


@given(finite, finite)
def test_preference_probabilities_are_complementary_and_bounded(ra: float, rb: float) -> None:
    """prefpipe's own logits: p(a > b) = 1 - p(b > a), both in [0, 1]."""
    a, b = torch.tensor([ra], dtype=torch.float64), torch.tensor([rb], dtype=torch.float64)
    p_ab = torch.sigmoid(preference_logits(a, b))
    p_ba = torch.sigmoid(preference_logits(b, a))
    assert 0.0 <= float(p_ab) <= 1.0
    assert float(p_ab + p_ba) == pytest.approx(1.0)
    if ra - rb > 1e-6:  # the segment with the higher return is the preferred one
        assert float(p_ab) > 0.5


@given(finite, finite)
def test_loss_is_symmetric_under_swapping_segments(ra: float, rb: float) -> None:
    a, b = torch.tensor([ra]), torch.tensor([rb])
    lab = torch.tensor([[1.0, 0.0]])
    swapped = torch.tensor([[0.0, 1.0]])
    assert float(bradley_terry_loss(a, b, lab)) == pytest.approx(
        float(bradley_terry_loss(b, a, swapped)), rel=1e-5, abs=1e-6
    )


@settings(max_examples=30)
@given(finite)
def test_tie_between_equal_segments_gives_zero_gradient(r: float) -> None:
    a = torch.tensor([r], requires_grad=True)
    b = torch.tensor([r], requires_grad=True)
    bradley_terry_loss(a, b, torch.tensor([[0.5, 0.5]])).backward()
    assert float(a.grad) == pytest.approx(0.0, abs=1e-7)
    assert float(b.grad) == pytest.approx(0.0, abs=1e-7)


@settings(max_examples=30)
@given(finite, finite)
def test_unrelated_label_contributes_no_gradient(ra: float, rb: float) -> None:
    a = torch.tensor([ra, 1.0], requires_grad=True)
    b = torch.tensor([rb, 0.0], requires_grad=True)
    labels = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
    bradley_terry_loss(a, b, labels).backward()
    assert float(a.grad[0]) == 0.0 and float(b.grad[0]) == 0.0
    assert float(a.grad[1]) < 0.0  # the labelled query still pulls R(a) up


def test_loss_matches_eq4_by_hand() -> None:
    a, b = torch.tensor([2.0]), torch.tensor([0.5])
    p = np.exp(2.0) / (np.exp(2.0) + np.exp(0.5))
    assert float(bradley_terry_loss(a, b, torch.tensor([[1.0, 0.0]]))) == pytest.approx(-np.log(p))
    tie = float(bradley_terry_loss(a, b, torch.tensor([[0.5, 0.5]])))
    assert tie == pytest.approx(-0.5 * np.log(p) - 0.5 * np.log(1 - p), rel=1e-6)


def test_ensemble_output_is_tanh_bounded_and_mean_of_members() -> None:
    m = RewardEnsemble(4, (8, 8), ensemble_size=3, seed=1)
    x = torch.randn(50, 4) * 100
    members = m.members(x)
    assert members.shape == (3, 50)
    assert torch.all(members.abs() <= 1)
    assert torch.allclose(m(x), members.mean(0))
    assert np.allclose(m.predict(x.numpy(), chunk=7), m(x).detach().numpy(), atol=1e-6)


def test_predict_gives_forward_bit_for_bit_whatever_the_last_chunk() -> None:
    """predict's preallocated buffers compute what forward computes, to the bit, including a
    short last chunk and no rows at all."""
    m = RewardEnsemble(11, (256, 256, 256), ensemble_size=3, seed=2)
    m.set_normalization(np.random.default_rng(0).normal(3.0, 2.0, (500, 11)).astype(np.float32))
    x = torch.as_tensor(np.random.default_rng(1).normal(3.0, 2.0, (2500, 11)), dtype=torch.float32)
    with torch.no_grad():
        expected = torch.cat([m(x[i : i + 1024]) for i in range(0, 2500, 1024)]).numpy()
    np.testing.assert_array_equal(m.predict(x.numpy(), chunk=1024), expected)
    assert m.predict(np.zeros((0, 11), np.float32)).shape == (0,)


def _linear_segments(
    rng: np.random.Generator, q: int, k: int, d: int, w: np.ndarray
) -> tuple[Segments, Segments, np.ndarray]:
    def seg() -> Segments:
        x = rng.normal(size=(q, k, d)).astype(np.float32)
        mask = np.ones((q, k), np.float32)
        return Segments(x, mask, np.zeros((q, k), np.float32), np.zeros((q, k, 1), np.float32))

    a, b = seg(), seg()
    ra = (a.obs_act @ w).sum(1)
    rb = (b.obs_act @ w).sum(1)
    labels = np.where((ra > rb)[:, None], [1.0, 0.0], [0.0, 1.0]).astype(np.float32)
    return a, b, labels


def test_fit_recovers_a_linear_preference() -> None:
    rng = np.random.default_rng(0)
    w = np.array([1.0, -0.5, 0.0], np.float32) * 0.2
    a, b, labels = _linear_segments(rng, 400, 5, 3, w)
    cfg = smoke_reward_model_config(
        hidden=(32, 32), ensemble_size=2, batch_size=32, val_fraction=0.25, learning_rate=3e-4,
        weight_decay=1e-5, noise_prob=0.1, seed=0,
    )  # fmt: skip
    model = RewardEnsemble(3, cfg.hidden, cfg.ensemble_size)
    before = preference_accuracy(model, a, b, labels)
    res = fit_reward_model(model, a, b, labels, cfg, rng, epochs=30)
    assert res.n_val == 100 and res.n_train == 300
    assert res.val_accuracy > 0.85 and before < 0.7
    ta, tb, tl = _linear_segments(rng, 200, 5, 3, w)
    assert preference_accuracy(model, ta, tb, tl) > 0.85


def test_segment_return_sums_real_and_absorbing_steps() -> None:
    m = RewardEnsemble(2, (4,), 1)
    x = np.array([[[1.0, 0.0], [1.0, 0.0], [0.5, 1.0]]], np.float32)  # last step absorbing
    seg = Segments(
        x,
        np.array([[1, 1, 0]], np.float32),
        np.zeros((1, 3), np.float32),
        np.zeros((1, 3, 1), np.float32),
    )
    with torch.no_grad():
        r = m(torch.as_tensor(x[0])).numpy()
        assert float(segment_returns(m, seg)) == pytest.approx(float(r.sum()), rel=1e-5)


def test_step_weights_count_an_ending_once_and_no_tail_window() -> None:
    mask = np.array(
        [
            [1, 1, 1, 1],  # live
            [1, 1, 0, 0],  # ends inside the window
            [0, 0, 0, 0],  # a tail window: starts after the ending
        ],
        np.float32,
    )
    np.testing.assert_array_equal(step_weights(mask, 0), np.ones((3, 4)))
    np.testing.assert_array_equal(
        step_weights(mask, 10), [[1, 1, 1, 1], [1, 1, 10, 0], [0, 0, 0, 0]]
    )


def test_a_transition_ending_model_pays_its_ending_once_in_fit_and_in_ppo() -> None:
    """The fit's segment return, the relabelled PPO step and the episode return agree."""
    from prefpipe.data import Episode
    from prefpipe.wrappers import LearnedReward, StepBatch, fixed_horizon_return

    m = RewardEnsemble(3, (8,), 2, seed=1, ending_steps=5)
    obs = np.array([[0.2], [0.4]], np.float32)
    act = np.zeros((2, 1), np.float32)
    end = np.array([0.9], np.float32)
    rows = np.array([[0.2, 0, 0], [0.4, 0, 0], [0.9, 0, 1], [0.9, 0, 1]], np.float32)
    seg = Segments(
        rows[None],
        np.array([[1, 1, 0, 0]], np.float32),
        np.zeros((1, 4), np.float32),
        np.zeros((1, 4, 1), np.float32),
    )
    r = m.predict(rows)
    want = float(r[0] + r[1] + 5 * r[2])  # the second absorbing row pays nothing
    assert float(segment_returns(m, seg)) == pytest.approx(want, rel=1e-5)
    assert float(distinct_step_returns(m, seg)[0]) == pytest.approx(want, rel=1e-5)
    fn = LearnedReward(m)
    np.testing.assert_array_equal(fn.absorbing(end[None]), [0.0])
    assert float(fn.ending(end[None])[0]) == pytest.approx(5 * float(r[2]), rel=1e-6)
    ep = Episode(obs, act, np.zeros(2, np.float32), np.zeros((2, 1), np.float32), True, end)
    assert fixed_horizon_return(fn, ep, horizon=100) == pytest.approx(want, rel=1e-5)
    batch = StepBatch(
        obs[:, None],
        act[:, None],
        np.zeros((2, 1), np.float32),
        np.array([[False], [True]]),
        np.stack([np.zeros(1, np.float32), end])[:, None],
        np.array([[1], [2]]),
    )
    got = batch.rewards(fn, gamma=0.99, horizon=100)[:, 0]
    np.testing.assert_allclose(got, [r[0], r[1] + 5 * r[2]], rtol=1e-5)


def test_save_load_roundtrip_and_bad_files(tmp_path) -> None:
    m = RewardEnsemble(5, (8,), 2, seed=3)
    m.set_normalization(np.random.default_rng(0).normal(3, 2, size=(10, 4, 5)))
    path = tmp_path / "r.pt"
    m.save(path, meta={"task": "lunar"})
    back = RewardEnsemble.load(path, input_dim=5)
    x = np.random.default_rng(1).normal(size=(7, 5)).astype(np.float32)
    assert np.allclose(back.predict(x), m.predict(x))
    with pytest.raises(DataError, match=r"r.pt: field 'input_dim' is 5"):
        RewardEnsemble.load(path, input_dim=6)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(DataError, match=r"bad.pt: not a readable reward model"):
        RewardEnsemble.load(bad)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(DataError, match=r"other.pt: not a prefpipe reward model"):
        RewardEnsemble.load(other)
    with pytest.raises(DataError, match="not found"):
        RewardEnsemble.load(tmp_path / "missing.pt")
    ended = RewardEnsemble(5, (8,), 2, ending_steps=50)
    ended.save(tmp_path / "e.pt")
    assert RewardEnsemble.load(tmp_path / "e.pt").ending_steps == 50
    blob = torch.load(tmp_path / "e.pt", weights_only=True)
    blob["ending_steps"] = -1
    torch.save(blob, tmp_path / "neg.pt")
    with pytest.raises(DataError, match=r"neg.pt: field 'ending_steps' is -1"):
        RewardEnsemble.load(tmp_path / "neg.pt")


def test_noise_prob_bounds_the_loss_of_a_confident_right_answer() -> None:
    a, b = torch.tensor([100.0]), torch.tensor([0.0])
    lab = torch.tensor([[1.0, 0.0]])
    assert float(bradley_terry_loss(a, b, lab)) == pytest.approx(0.0, abs=1e-6)
    floor = -np.log(1 - 0.1 / 2)
    assert float(bradley_terry_loss(a, b, lab, noise_prob=0.1)) == pytest.approx(floor, rel=1e-5)
    # and a confidently wrong answer costs at most -log(noise_prob / 2)
    wrong = float(bradley_terry_loss(b, a, lab, noise_prob=0.1))
    assert wrong == pytest.approx(-np.log(0.05), rel=1e-4)


def test_a_model_with_a_non_finite_weight_is_never_written_nor_loaded(tmp_path) -> None:
    model = RewardEnsemble(5, (8,), 2, seed=0)
    good = tmp_path / "good.pt"
    model.save(good)
    with torch.no_grad():
        next(model.parameters()).view(-1)[0] = float("nan")
    bad = tmp_path / "bad.pt"
    with pytest.raises(DataError, match=r"bad.pt: reward model field 'state_dict\..*' holds NaN"):
        model.save(bad)
    assert not bad.exists() and list(tmp_path.iterdir()) == [good]
    # A file someone else wrote with a NaN weight is refused on load, naming the field.
    blob = torch.load(good, weights_only=True)
    key = next(iter(blob["state_dict"]))
    blob["state_dict"][key] = torch.full_like(blob["state_dict"][key], float("inf"))
    torch.save(blob, bad)
    with pytest.raises(DataError, match=rf"bad.pt: reward model field 'state_dict.{key}'"):
        RewardEnsemble.load(bad, 5)


def test_distinct_step_returns_equal_segment_returns_on_overlapping_segments() -> None:
    from prefpipe.pairs import make_queries, query_segments
    from tests.conftest import make_rollouts

    r = make_rollouts(np.random.default_rng(0))  # 3 episodes, two of them end in absorbing steps
    queries = make_queries(r, 8, 60, 1, np.random.default_rng(1))  # 120 windows of 67 steps
    a, b = query_segments(r, queries, 8)
    model = RewardEnsemble(r.input_dim, (16, 16), ensemble_size=3, seed=0)
    with torch.no_grad():
        for seg in (a, b):
            np.testing.assert_allclose(
                distinct_step_returns(model, seg), segment_returns(model, seg).numpy(), atol=1e-5
            )
