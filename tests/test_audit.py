"""The learned-reward audit on episodes whose endings and returns are known."""

from __future__ import annotations

import numpy as np
import pytest

from prefpipe.audit import audit_reward, ending, fixed_horizon_return, preference_agreement
from prefpipe.data import Episode, Rollouts
from prefpipe.tasks import get_task
from prefpipe.teachers import Teacher


class ObsReward:
    """A stand-in learned reward: the first observation entry, on steps and absorbing states."""

    def __call__(self, obs, act, env_reward):
        return obs[:, 0].astype(np.float64)

    def absorbing(self, terminal_obs):
        return terminal_obs[:, 0].astype(np.float64)

    def ending(self, terminal_obs):
        return np.zeros(len(terminal_obs))


def _episode(n: int, last_reward: float | None, level: float, absorbing: float) -> Episode:
    reward = np.zeros(n, np.float32)
    if last_reward is not None:
        reward[-1] = last_reward
    return Episode(
        obs=np.full((n, 8), level, np.float32),
        act=np.zeros((n, 2), np.float32),
        env_reward=reward,
        features=np.zeros((n, 6), np.float32),
        terminated=last_reward is not None,
        terminal_obs=np.full(8, absorbing, np.float32) if last_reward is not None else None,
    )


def test_endings_follow_the_tasks_own_episode_stats() -> None:
    lunar = get_task("lunar")
    assert ending(lunar, _episode(5, -100.0, 0, 0)) == "crash"
    assert ending(lunar, _episode(5, 100.0, 0, 0)) == "success"
    assert ending(lunar, _episode(5, None, 0, 0)) == "timeout"
    assert ending(lunar, _episode(5, 3.0, 0, 0)) == "other"


def test_absorbing_value_per_ending_and_rank_agreement() -> None:
    lunar = get_task("lunar")
    crashes = [_episode(10, -100.0, 0.1, a) for a in (0.5, 0.7)]  # crashes pay for ending: bad
    landings = [_episode(10, 100.0, 0.1, a) for a in (0.2, 0.4)]
    hovering = [_episode(20, None, 0.3, 0.0)]
    episodes = {"sampled": crashes, "pi_beta": [*landings, *hovering]}

    def truth(ep: Episode) -> float:
        return float(ep.env_reward.sum())

    out = audit_reward(lunar, ObsReward(), truth, episodes, horizon=20)
    assert out["absorbing_crash"] == pytest.approx(0.6)
    assert out["absorbing_success"] == pytest.approx(0.3)
    assert out["n_crash"] == 2 and out["n_success"] == 2 and "n_timeout" not in out
    assert out["live_reward"] == pytest.approx((4 * 10 * 0.1 + 20 * 0.3) / 60)
    # Learned fixed-horizon returns: crashes 1 + 10 * (0.5, 0.7) = 6, 8; landings 3, 5; hover 6.
    assert fixed_horizon_return(ObsReward(), crashes[0], 20) == pytest.approx(6.0)
    assert out["kendall_sampled"] is None  # both crashes have the same true return: no spread
    # True returns: crashes -100, landings +100, hovering 0; learned ranks crashes highest.
    assert out["kendall_all"] is not None and out["kendall_all"] < 0
    good = audit_reward(lunar, ObsReward(), lambda ep: fixed_horizon_return(ObsReward(), ep, 20),
                        episodes, horizon=20)  # fmt: skip
    assert good["kendall_all"] == pytest.approx(1.0)


LUNAR_FEATURES = get_task("lunar").feature_names


def _lunar_rollouts(rng: np.random.Generator, n_eps: int = 12, n: int = 60) -> Rollouts:
    """Random LunarLander-like episodes: x on either side of the pad, descending, random env
    rewards of about R_p's size, so R_p decides a good share of the pairs."""
    eps = []
    for _ in range(n_eps):
        feats = np.zeros((n, 6), np.float32)
        feats[:, 0] = rng.choice([-0.5, 0.5])  # the whole episode left or right of the pad
        feats[:, 3] = -rng.uniform(0.0, 0.3, n)  # descending
        eps.append(
            Episode(
                obs=rng.normal(size=(n, 8)).astype(np.float32),
                act=np.zeros((n, 2), np.float32),
                env_reward=rng.normal(0, 0.3, n).astype(np.float32),
                features=feats,
                terminated=False,
            )
        )
    return Rollouts.from_episodes(eps, LUNAR_FEATURES)


def test_preference_agreement_tells_a_reward_that_learned_r_p_from_one_that_did_not() -> None:
    lunar = get_task("lunar")
    rollouts = _lunar_rollouts(np.random.default_rng(0))
    oracle = Teacher.oracle(lunar, 2.0)
    beta_only = Teacher.oracle(lunar, 0.0)

    def agreement(returns):
        return preference_agreement(
            returns, oracle, rollouts, 20, 400, np.random.default_rng(1), pairing="same_time"
        )

    good = agreement(oracle.returns)  # R^_H = R_H exactly
    assert good["pair_accuracy"] == 1.0 and good["preference_accuracy"] == 1.0
    assert good["preference_pairs"] > 40  # R_p decides a fair share of these pairs
    blind = agreement(beta_only.returns)  # R^_H = R_beta: it never learned the preference
    assert blind["preference_accuracy"] == 0.0
    assert blind["pairs"] == good["pairs"] and blind["pair_accuracy"] < 1.0
    pairs = good["pairs"]
    assert blind["pair_accuracy"] == pytest.approx(1 - good["preference_pairs"] / pairs)
