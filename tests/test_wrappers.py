from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from prefpipe.reward_model import RewardEnsemble
from prefpipe.tasks import get_task
from prefpipe.training import make_ppo, make_venv, seed_envs
from prefpipe.wrappers import EnvReward, LearnedReward, Scalarized, absorbing_tail
from tests.conftest import smoke_task_config

LUNAR = get_task("lunar")
TINY = smoke_task_config(ppo={"n_envs": 2, "n_steps": 64, "batch_size": 64, "net_arch": (8,)})


class Const:
    """A reward of ``value`` on every step and ``absorbing_value`` on absorbing steps."""

    def __init__(self, value: float, absorbing_value: float = 0.0):
        self.value, self.absorbing_value = value, absorbing_value

    def __call__(self, obs, act, env_reward):
        return np.full(len(obs), self.value, np.float32)

    def absorbing(self, terminal_obs):
        return np.full(len(terminal_obs), self.absorbing_value, np.float32)

    def ending(self, terminal_obs):
        return np.zeros(len(terminal_obs), np.float32)


def test_scalarized_reward_is_the_omega_weighted_sum() -> None:
    obs = np.zeros((4, 3), np.float32)
    act = np.zeros((4, 2), np.float32)
    env_r = np.array([1.0, -2.0, 0.5, 0.0], np.float32)
    fn = Scalarized(0.25, 0.75, EnvReward(2.0), Const(-1.0, 0.5))
    np.testing.assert_allclose(fn(obs, act, env_r), 0.25 * 2 * env_r - 0.75)
    np.testing.assert_allclose(fn.absorbing(obs), 0.75 * 0.5)
    only_h = Scalarized(0.0, 1.0, Const(float("nan")), Const(0.3))  # a 0-weight term is not run
    np.testing.assert_allclose(only_h(obs, act, env_r), 0.3)


def test_learned_reward_flags_absorbing_inputs() -> None:
    m = RewardEnsemble(8 + 2 + 1, (8,), 2)
    obs = np.random.default_rng(0).normal(size=(5, 8)).astype(np.float32)
    act = np.ones((5, 2), np.float32)
    fn = LearnedReward(m)
    with torch.no_grad():
        real = m(
            torch.as_tensor(np.concatenate([obs, act, np.zeros((5, 1))], 1), dtype=torch.float32)
        )
        absorbing = m(
            torch.as_tensor(np.concatenate([obs, 0 * act, np.ones((5, 1))], 1), dtype=torch.float32)
        )
    np.testing.assert_allclose(fn(obs, act, np.zeros(5)), real.numpy(), atol=1e-6)
    np.testing.assert_allclose(fn.absorbing(obs), absorbing.numpy(), atol=1e-6)


def test_bfloat16_relabelling_is_close_to_float32_but_not_the_same() -> None:
    m = RewardEnsemble(8 + 2 + 1, (256, 256, 256), 3)
    rng = np.random.default_rng(0)
    obs, act = rng.normal(size=(4096, 8)).astype(np.float32), rng.normal(size=(4096, 2))
    f32, bf16 = LearnedReward(m), LearnedReward(m, bfloat16=True)
    r32, r16 = f32(obs, act.astype(np.float32), np.zeros(4096)), bf16(obs, act, np.zeros(4096))
    assert r16.dtype == np.float32 and r16.shape == r32.shape
    assert np.abs(r16 - r32).max() < 2e-2 and np.corrcoef(r16, r32)[0, 1] > 0.999
    assert not np.array_equal(r16, r32)  # it does run in bfloat16
    assert np.abs(bf16.absorbing(obs) - f32.absorbing(obs)).max() < 2e-2


def test_absorbing_tail_counts_discounted_steps_to_the_time_limit() -> None:
    assert absorbing_tail(1.0, np.array([3]))[0] == 3
    assert absorbing_tail(0.5, np.array([2]))[0] == pytest.approx(0.5 + 0.25)
    assert absorbing_tail(0.9, np.array([0]))[0] == 0
    assert absorbing_tail(0.9, np.array([np.inf]))[0] == pytest.approx(9.0)


def test_recorder_episodes_match_what_the_env_returned() -> None:
    venv, rec = make_venv(LUNAR, TINY)
    model = make_ppo(venv, TINY.ppo, seed=3)
    seed_envs(venv, 3)
    model.learn(2 * 64 * 4)
    assert len(rec.episodes) == len(rec.curve) > 0
    monitor_returns = [info["r"] for info in model.ep_info_buffer]
    ours = [c["env_return"] for c in rec.curve]
    np.testing.assert_allclose(ours[-len(monitor_returns) :], monitor_returns, rtol=1e-4)
    for ep in rec.episodes:
        np.testing.assert_array_equal(ep.features[:, 0], ep.obs[:, 0])  # lunar feature x
        assert ep.terminated == (len(ep.env_reward) < 1000)


def test_relabelling_ppo_trains_on_the_learned_reward_with_absorbing_tail() -> None:
    venv, rec = make_venv(LUNAR, TINY)
    model = make_ppo(venv, TINY.ppo, seed=0)
    seed_envs(venv, 0)
    model.reward_fn, model.recorder = Const(0.25, absorbing_value=-1.0), rec
    model.learn(64 * 2 * 3)
    steps = rec.last_steps(64)
    expected = 0.25 + steps.terminal * (
        -1.0 * absorbing_tail(model.gamma, rec.horizon - steps.length)
    )
    # No time-limit truncations at this budget, so the buffer holds exactly our rewards.
    assert steps.terminal.any()
    np.testing.assert_allclose(model.rollout_buffer.rewards, expected, rtol=1e-5)


def test_recorder_episodes_are_the_exact_steps_each_env_saw() -> None:
    cfg = smoke_task_config(ppo={"n_envs": 2, "n_steps": 8, "batch_size": 16, "net_arch": (8,)})
    venv, rec = make_venv(LUNAR, cfg)
    seed_envs(venv, 1)
    obs = venv.reset()
    rng = np.random.default_rng(0)
    seen: list[list[np.ndarray]] = [[], []]  # observations env 0 / env 1 acted on, per episode
    expected: list[tuple[int, np.ndarray, float]] = []
    while len(expected) < 4:
        act = rng.uniform(-1, 1, size=(2, 2)).astype(np.float32)
        for i in range(2):
            seen[i].append(obs[i].copy())
        obs, _, dones, infos = venv.step(act)
        for i in np.flatnonzero(dones):
            expected.append((int(i), np.stack(seen[i]), float(infos[i]["episode"]["r"])))
            seen[i] = []
    assert len(rec.episodes) == len(expected)
    for ep, (_, obs_seen, monitor_return) in zip(rec.episodes, expected, strict=True):
        np.testing.assert_array_equal(ep.obs, obs_seen)
        assert float(ep.env_reward.sum()) == pytest.approx(monitor_return, rel=1e-4, abs=1e-3)
        assert len(ep.act) == len(ep.env_reward) == len(obs_seen)


def test_run_policy_returns_more_episodes_than_the_recorder_keeps(tmp_path) -> None:
    from prefpipe.pipeline.rollouts import run_policy
    from prefpipe.policy_io import save_policy

    cfg = smoke_task_config(ppo={"n_envs": 1, "n_steps": 16, "batch_size": 16, "net_arch": (4,)})
    venv, rec = make_venv(LUNAR, cfg)
    model = make_ppo(venv, cfg.ppo, seed=0)
    save_policy(model, venv, tmp_path / "p")
    rec.episodes = type(rec.episodes)(maxlen=3)  # a tiny deque makes the old bug show fast
    eps = run_policy(LUNAR, cfg, tmp_path / "p", episodes=5, seed=7, deterministic=True)
    assert len(eps) == 5


def test_run_policy_batch_starts_each_episode_where_run_policy_does(tmp_path) -> None:
    from prefpipe.pipeline.rollouts import run_policy, run_policy_batch
    from prefpipe.policy_io import load_policy, save_policy

    cfg = smoke_task_config(ppo={"n_envs": 1, "n_steps": 16, "batch_size": 16, "net_arch": (4,)})
    venv, _ = make_venv(LUNAR, cfg)
    save_policy(make_ppo(venv, cfg.ppo, seed=0), venv, tmp_path / "p")
    one = run_policy(LUNAR, cfg, tmp_path / "p", episodes=4, seed=7, deterministic=True)
    side = run_policy_batch(LUNAR, cfg, tmp_path / "p", episodes=4, seed=7, deterministic=True)
    assert len(side) == 4
    for a, b in zip(one, side, strict=True):
        np.testing.assert_array_equal(a.obs[0], b.obs[0])  # env i reset with seed + i
    # Each kept episode is one whole episode of the deterministic policy: its actions are the
    # policy's at its own observations, and it ends by termination or the time limit.
    model = load_policy(tmp_path / "p", make_venv(LUNAR, cfg, n_envs=1)[0], training=False)
    for ep in side:
        np.testing.assert_allclose(model.predict(ep.obs, deterministic=True)[0], ep.act, atol=1e-5)
        assert ep.terminated or len(ep.act) == 1000
    random_eps = run_policy_batch(LUNAR, cfg, None, episodes=3, seed=7, deterministic=False)
    assert [ep.obs[0].tolist() for ep in random_eps] == [ep.obs[0].tolist() for ep in one[:3]]


def test_relabelling_after_load_keeps_the_timeout_bootstrap(tmp_path) -> None:
    from prefpipe.policy_io import load_policy, save_policy

    # A 20-step time limit: truncations inside one rollout, so SB3 adds gamma * V(s_T) there.
    cfg = smoke_task_config(
        ppo={"n_envs": 2, "n_steps": 64, "batch_size": 64, "net_arch": (8,)},
        env_kwargs={"max_episode_steps": 20},
    )
    venv, _rec = make_venv(LUNAR, cfg)
    model = make_ppo(venv, cfg.ppo, seed=0)
    save_policy(model, venv, tmp_path / "p")
    venv2, rec2 = make_venv(LUNAR, cfg)
    loaded = load_policy(tmp_path / "p", venv2)
    seed_envs(venv2, 0)
    loaded.reward_fn, loaded.recorder = Const(0.0), rec2
    loaded.learn(64 * 2)
    steps = rec2.last_steps(64)
    extra = loaded.rollout_buffer.rewards - 0.0  # what is left besides our reward of 0
    truncated = (steps.length == 20) & ~steps.terminal
    assert truncated.any()
    assert np.all(extra[~truncated & ~steps.terminal] == 0)
    assert np.any(extra[truncated] != 0)  # gamma * V(terminal obs) survived relabelling


def test_standardized_reward_has_mean_0_std_1_on_its_data_and_shifts_absorbing_alike() -> None:
    from prefpipe.wrappers import Standardized

    rng = np.random.default_rng(0)
    obs, act = rng.normal(size=(500, 8)).astype(np.float32), np.zeros((500, 2), np.float32)

    class Linear:
        def __call__(self, o, a, r):
            return 0.3 + 0.5 * o[:, 0]

        def absorbing(self, t):
            return np.full(len(t), 0.7)

        def ending(self, t):
            return np.full(len(t), 2.0)

    std = Standardized.fitted(Linear(), obs, act)
    r = std(obs, act, np.zeros(500, np.float32))
    assert abs(float(r.mean())) < 1e-5 and float(r.std()) == pytest.approx(1.0, rel=1e-4)
    # Absorbing steps move with the same shift and scale: (0.7 - mean) / std.
    assert std.absorbing(obs[:2])[0] == pytest.approx((0.7 - std.mean) / std.std, rel=1e-5)
    # A one-off ending is scaled, not shifted: 2.0 / std, not (2.0 - mean) / std.
    assert std.ending(obs[:2])[0] == pytest.approx(2.0 / std.std, rel=1e-5)


def test_critic_warmup_moves_the_value_function_only() -> None:
    from prefpipe.training import warmup_critic

    venv, rec = make_venv(LUNAR, TINY)
    model = make_ppo(venv, TINY.ppo, seed=0)
    seed_envs(venv, 0)
    model.reward_fn, model.recorder = Const(1.0), rec
    pol = model.policy
    actor = {n: p.detach().clone() for n, p in pol.named_parameters() if "value" not in n}
    critic = {n: p.detach().clone() for n, p in pol.named_parameters() if "value" in n}
    warmup_critic(model, 2 * 64)
    for n, p in pol.named_parameters():
        if n in actor and not n.startswith("mlp_extractor.value_net"):
            assert torch.equal(p, actor[n]), n
    assert any(not torch.equal(p, critic[n]) for n, p in pol.named_parameters() if n in critic)
    assert all(p.requires_grad for p in pol.parameters())


def test_collect_episodes_ends_when_the_recorder_keeps_fewer_steps_than_asked() -> None:
    """Hopper's random episodes are ~20 steps: 200 kept episodes hold fewer steps than asked."""
    from prefpipe.training import collect_episodes

    venv, rec = make_venv(LUNAR, TINY)
    model = make_ppo(venv, TINY.ppo, seed=0)
    seed_envs(venv, 0)
    rec.episodes = type(rec.episodes)(maxlen=2)
    collect_episodes(model, venv, rec, min_steps=600)
    assert sum(c["length"] for c in rec.curve) >= 600 and len(rec.episodes) == 2


def test_held_noise_is_one_draw_per_hold_and_plain_noise_at_hold_one() -> None:
    from prefpipe.pipeline.rollouts import HeldNoise

    plain = np.random.default_rng(3)
    one = HeldNoise(3, 1)
    for _ in range(5):
        np.testing.assert_array_equal(one((2,)), plain.standard_normal((2,)))

    held = HeldNoise(3, 4)
    draws = [held((2,)).copy() for _ in range(10)]
    assert all(np.array_equal(draws[0], d) for d in draws[1:4])
    assert not np.array_equal(draws[3], draws[4])
    assert all(np.array_equal(draws[4], d) for d in draws[5:8])
    held.reset()  # an episode starts: a fresh draw at once, not after the block ends
    assert not np.array_equal(held((2,)), draws[8])
    with pytest.raises(ValueError, match="noise_hold = 0"):
        HeldNoise(0, 0)


def test_run_policy_holds_the_action_noise_for_noise_hold_steps(tmp_path) -> None:
    from prefpipe.pipeline.rollouts import run_policy
    from prefpipe.policy_io import save_policy

    cfg = smoke_task_config(ppo={"n_envs": 1, "n_steps": 16, "batch_size": 16, "net_arch": (4,)})
    venv, _ = make_venv(LUNAR, cfg)
    save_policy(make_ppo(venv, cfg.ppo, seed=0), venv, tmp_path / "p")
    clean = run_policy(LUNAR, cfg, tmp_path / "p", 1, seed=7, deterministic=True)[0]
    # noise 1e-3 keeps the trajectory (and so the policy's mean action) nearly the same
    noisy = run_policy(LUNAR, cfg, tmp_path / "p", 1, 7, True, action_noise=1e-3, noise_hold=5)[0]
    n = min(len(clean.act), len(noisy.act), 20)
    delta = (noisy.act[:n] - clean.act[:n]) / 1e-3
    np.testing.assert_allclose(delta[0:5], np.broadcast_to(delta[0], (5, 2)), atol=0.05)
    assert np.abs(delta[5] - delta[4]).max() > 0.05


def test_sweep_anneals_the_learning_rate_per_update_after_the_warmup(tmp_path: Path) -> None:
    from prefpipe.pipeline.sweep import annealed_learning_rate
    from prefpipe.policy_io import load_policy, save_policy
    from prefpipe.training import warmup_critic

    venv, rec = make_venv(LUNAR, TINY)
    model = make_ppo(venv, TINY.ppo, seed=0)
    seed_envs(venv, 0)
    model.reward_fn, model.recorder = Const(1.0), rec
    lr0, rollout = float(model.learning_rate), 2 * 64
    seen: list[float] = []
    train = model.train

    def recording_train() -> None:
        train()
        seen.append(model.policy.optimizer.param_groups[0]["lr"])

    model.train = recording_train  # type: ignore[method-assign]
    warmup_critic(model, rollout)  # one update at the constant rate
    with annealed_learning_rate(model, 4 * rollout):
        for _ in range(2):  # the sweep calls learn once per chunk: the schedule spans the calls
            model.learn(2 * rollout, reset_num_timesteps=False)
    assert seen == pytest.approx([lr0, lr0, 0.75 * lr0, 0.5 * lr0, 0.25 * lr0])
    # Back at the constant rate, so the saved policy passes its loader's optimizer check.
    assert model.policy.optimizer.param_groups[0]["lr"] == lr0
    save_policy(model, venv, tmp_path / "p")
    loaded = load_policy(tmp_path / "p", make_venv(LUNAR, TINY)[0])
    assert loaded.policy.optimizer.param_groups[0]["lr"] == lr0
