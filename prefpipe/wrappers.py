"""Rewards PPO can train on, and the VecEnv wrapper that records what PPO sees.

The recorder sits between the Monitor-wrapped envs and PPO (inside VecNormalize, when used, so
reward models and task features see raw observations). It records every step (observation,
action, env reward, task features) into per-env episodes, which the online query loop cuts
segments from, and keeps a learning curve of finished episodes: true env return, oracle return,
task metric. The learned reward itself is computed once per rollout, batched over all its steps,
by :class:`prefpipe.training.RelabelingPPO`: one ensemble forward pass of 16k rows instead of
1,000 small ones, which is what keeps the wrapper's cost under 5% of PPO's.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from prefpipe.data import Episode, Rollouts, reward_inputs
from prefpipe.reward_model import RewardEnsemble
from prefpipe.tasks import Task


class RewardFn(Protocol):
    """A reward PPO can train on, for batches of steps."""

    def __call__(self, obs: np.ndarray, act: np.ndarray, env_reward: np.ndarray) -> np.ndarray:
        """Reward ``[B]`` of real steps from observations, actions and env rewards."""
        ...

    def absorbing(self, terminal_obs: np.ndarray) -> np.ndarray:
        """Reward ``[B]`` of one absorbing step after each terminal observation."""
        ...

    def ending(self, terminal_obs: np.ndarray) -> np.ndarray:
        """Reward ``[B]`` paid once, on the terminal transition into each terminal observation
        (on top of the step's own reward and the absorbing steps after it)."""
        ...


@dataclass(frozen=True)
class EnvReward:
    """The env's own reward R_beta, scaled; its absorbing reward is 0, as in the env."""

    scale: float = 1.0

    def __call__(self, obs: np.ndarray, act: np.ndarray, env_reward: np.ndarray) -> np.ndarray:
        return self.scale * env_reward

    def absorbing(self, terminal_obs: np.ndarray) -> np.ndarray:
        return np.zeros(len(terminal_obs), dtype=np.float32)

    def ending(self, terminal_obs: np.ndarray) -> np.ndarray:
        return np.zeros(len(terminal_obs), dtype=np.float32)


@dataclass(frozen=True)
class LearnedReward:
    """A reward model R^(s, a) in [-1, 1], absorbing steps included."""

    model: RewardEnsemble
    bfloat16: bool = False
    """The ensemble's matmuls in bfloat16 (``reward_model.bfloat16``)."""

    def __call__(self, obs: np.ndarray, act: np.ndarray, env_reward: np.ndarray) -> np.ndarray:
        return self.model.predict(reward_inputs(obs, act, 0.0), bfloat16=self.bfloat16)

    def _absorbing_inputs(self, terminal_obs: np.ndarray) -> np.ndarray:
        act_dim = self.model.input_dim - terminal_obs.shape[1] - 1
        act = np.zeros((len(terminal_obs), act_dim), dtype=np.float32)
        return reward_inputs(terminal_obs, act, 1.0)

    def absorbing(self, terminal_obs: np.ndarray) -> np.ndarray:
        if self.model.ending_steps:  # the ending is paid once (:meth:`ending`), then 0
            return np.zeros(len(terminal_obs), dtype=np.float32)
        return self.model.predict(self._absorbing_inputs(terminal_obs), bfloat16=self.bfloat16)

    def ending(self, terminal_obs: np.ndarray) -> np.ndarray:
        """``ending_steps`` times the model's output on the absorbing state, as the fit counts
        it (:func:`prefpipe.reward_model.step_weights`); 0 for a per-step model."""
        if not self.model.ending_steps:
            return np.zeros(len(terminal_obs), dtype=np.float32)
        x = self._absorbing_inputs(terminal_obs)
        r = self.model.predict(x, bfloat16=self.bfloat16)
        return (self.model.ending_steps * r).astype(np.float32)


@dataclass(frozen=True)
class Standardized:
    """``(fn - mean) / std`` on every step, absorbing ones included, with ``mean`` and ``std``
    of ``fn`` on real steps of some data (:meth:`fitted`). In the fixed-horizon view (every
    episode lasts to the time limit) the shift ranks no policy differently; the scale decides how
    much each model weighs in an Omega mix."""

    fn: RewardFn
    mean: float = 0.0
    std: float = 1.0

    @classmethod
    def fitted(cls, fn: RewardFn, obs: np.ndarray, act: np.ndarray) -> Standardized:
        r = np.asarray(fn(obs, act, np.zeros(len(obs), np.float32)), dtype=np.float64)
        return cls(fn, float(r.mean()), float(max(r.std(), 1e-3)))

    def __call__(self, obs: np.ndarray, act: np.ndarray, env_reward: np.ndarray) -> np.ndarray:
        return ((self.fn(obs, act, env_reward) - self.mean) / self.std).astype(np.float32)

    def absorbing(self, terminal_obs: np.ndarray) -> np.ndarray:
        return ((self.fn.absorbing(terminal_obs) - self.mean) / self.std).astype(np.float32)

    def ending(self, terminal_obs: np.ndarray) -> np.ndarray:
        """Scaled, not shifted: a one-off payment is not a step."""
        return (self.fn.ending(terminal_obs) / self.std).astype(np.float32)


@dataclass(frozen=True)
class Scalarized:
    """Omega_beta * baseline + Omega_H * human; terms with weight 0 are not computed."""

    omega_beta: float
    omega_human: float
    baseline: RewardFn
    human: RewardFn

    def _terms(self) -> list[tuple[float, RewardFn]]:
        return [
            (w, f)
            for w, f in ((self.omega_beta, self.baseline), (self.omega_human, self.human))
            if w
        ]

    def __call__(self, obs: np.ndarray, act: np.ndarray, env_reward: np.ndarray) -> np.ndarray:
        r = np.zeros(len(obs), dtype=np.float32)
        for w, fn in self._terms():
            r += w * fn(obs, act, env_reward)
        return r

    def absorbing(self, terminal_obs: np.ndarray) -> np.ndarray:
        r = np.zeros(len(terminal_obs), dtype=np.float32)
        for w, fn in self._terms():
            r += w * fn.absorbing(terminal_obs)
        return r

    def ending(self, terminal_obs: np.ndarray) -> np.ndarray:
        r = np.zeros(len(terminal_obs), dtype=np.float32)
        for w, fn in self._terms():
            r += w * fn.ending(terminal_obs)
        return r


def fixed_horizon_return(fn: RewardFn, ep: Episode, horizon: int | None) -> float:
    """Undiscounted return of ``fn`` over ``ep`` in the fixed-horizon view (what PPO compares
    living on against): a terminated episode earns its ending once and the absorbing reward for
    every step left to the time limit."""
    total = float(fn(ep.obs, ep.act, ep.env_reward).sum())
    if ep.terminated and ep.terminal_obs is not None:
        end = ep.terminal_obs[None]
        total += float(fn.ending(end)[0])
        if horizon is not None:
            total += max(horizon - len(ep.env_reward), 0) * float(fn.absorbing(end)[0])
    return total


def absorbing_tail(gamma: float, remaining: np.ndarray) -> np.ndarray:
    """Discounted count of absorbing steps after a terminal transition, up to the time limit:
    ``sum_{j=1..H} gamma^j`` for ``H`` remaining steps (the fixed-horizon view)."""
    h = np.maximum(np.asarray(remaining, dtype=np.float64), 0)
    if gamma == 1.0:
        return h
    return gamma * (1 - gamma**h) / (1 - gamma)


@dataclass(frozen=True)
class StepBatch:
    """Recorded vector steps, each field ``[T, n_envs, ...]``."""

    obs: np.ndarray
    act: np.ndarray
    env_reward: np.ndarray
    terminal: np.ndarray
    """bool: the step ended its episode in a terminal (not time-limit) state."""
    terminal_obs: np.ndarray
    """The absorbing state where ``terminal``, zeros elsewhere."""
    length: np.ndarray
    """Steps of the episode so far, this one included."""

    def rewards(self, reward_fn: RewardFn, gamma: float, horizon: int | None) -> np.ndarray:
        """``reward_fn`` on every step, plus, on terminal steps, its ending and its absorbing
        reward for each step left to the time limit (discounted by ``gamma``), ``[T, n_envs]``."""
        t, n = self.env_reward.shape
        r = np.asarray(
            reward_fn(
                self.obs.reshape(t * n, -1),
                self.act.reshape(t * n, -1),
                self.env_reward.reshape(-1),
            ),
            dtype=np.float32,
        ).reshape(t, n)
        if self.terminal.any():
            rows, cols = np.nonzero(self.terminal)
            remaining = (np.inf if horizon is None else horizon) - self.length[rows, cols]
            terminal_obs = self.terminal_obs[rows, cols]
            r[rows, cols] += absorbing_tail(gamma, remaining) * reward_fn.absorbing(terminal_obs)
            r[rows, cols] += reward_fn.ending(terminal_obs)
        return r


class RecordingVecEnv(VecEnvWrapper):
    """Records every step and keeps a learning curve; the reward passes through unchanged.

    Steps are stored as whole batches in ring buffers (no per-env Python work per step), which
    keeps this wrapper off the PPO hot path. :meth:`last_steps` hands the latest rollout's raw
    steps to :class:`prefpipe.training.RelabelingPPO`, which computes the learned reward for the
    whole rollout in one batched call.

    Args:
        venv: the vectorized env (Monitor-wrapped inside, so ``info['episode']`` still gives
            the true env return).
        task: gives the per-step features.
        oracle_weight: weight of R_p in the oracle return logged in the learning curve.
        keep_episodes: how many finished episodes to keep for query sampling.
        keep_steps: vector steps of history to keep for relabelling (at least PPO's n_steps).
        horizon: the env's time limit; absorbing steps last until it (None: forever).
    """

    def __init__(
        self,
        venv: VecEnv,
        task: Task,
        oracle_weight: float = 1.0,
        keep_episodes: int = 200,
        keep_steps: int = 1,
        horizon: int | None = None,
    ):
        super().__init__(venv)
        self.task = task
        self.horizon = horizon
        self.oracle_weight = oracle_weight
        self.keep_steps = keep_steps
        self.episodes: deque[Episode] = deque(maxlen=keep_episodes)
        self.curve: list[dict[str, float]] = []
        self.num_steps = 0
        self._last_obs: np.ndarray | None = None
        self._actions: np.ndarray | None = None
        self._clear()

    def _clear(self) -> None:
        # Ring buffers of whole vector steps, [capacity, n_envs, ...]; they double when an
        # episode outgrows them. Global step t lives in slot t % capacity.
        self._cap = 0
        self._bufs: list[np.ndarray] = []
        self._now = 0  # global index of the next vector step
        self._ep_start = np.zeros(self.num_envs, dtype=np.int64)

    def _store(self, fields: tuple[np.ndarray, ...]) -> None:
        if not self._bufs:
            self._cap = max(1024, 2 * self.keep_steps)
            self._bufs = [np.zeros((self._cap, *f.shape), dtype=np.float32) for f in fields]
        oldest = min(int(self._ep_start.min()), self._now - self.keep_steps)
        if self._now - oldest >= self._cap:
            self._grow(oldest)
        slot = self._now % self._cap
        for buf, f in zip(self._bufs, fields, strict=True):
            buf[slot] = f
        self._now += 1

    def _grow(self, oldest: int) -> None:
        idx = np.arange(oldest, self._now) % self._cap
        new_cap = 2 * self._cap
        new_bufs = []
        for buf in self._bufs:
            nb = np.zeros((new_cap, *buf.shape[1:]), dtype=np.float32)
            nb[np.arange(oldest, self._now) % new_cap] = buf[idx]
            new_bufs.append(nb)
        self._cap, self._bufs = new_cap, new_bufs

    def reset(self) -> Any:
        obs = self.venv.reset()
        self._last_obs = np.asarray(obs, dtype=np.float32)
        self._clear()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, env_rewards, dones, infos = self.venv.step_wait()
        assert self._last_obs is not None and self._actions is not None, "step before reset"
        terminal = np.zeros(self.num_envs, dtype=np.float32)
        terminal_obs = np.zeros_like(self._last_obs)
        done_idx = np.flatnonzero(dones)
        for i in done_idx:
            if not infos[i].get("TimeLimit.truncated", False):
                terminal[i] = 1.0
                terminal_obs[i] = infos[i]["terminal_observation"]
        length = (self._now - self._ep_start + 1).astype(np.float32)
        feats = self.task.features(self._last_obs, infos)
        # Copied into the ring buffer before SB3 adds its timeout bootstrap to ``env_rewards``.
        self._store(
            (self._last_obs, self._actions, env_rewards, feats, terminal, terminal_obs, length)
        )
        self.num_steps += self.num_envs
        for i in done_idx:
            self._finish(int(i), terminated=bool(terminal[i]), terminal_obs=terminal_obs[i])
        self._last_obs = np.asarray(obs, dtype=np.float32)
        return obs, env_rewards, dones, infos

    def _finish(self, i: int, terminated: bool, terminal_obs: np.ndarray) -> None:
        idx = np.arange(int(self._ep_start[i]), self._now) % self._cap
        obs, act, rew, feats = (buf[idx, i] for buf in self._bufs[:4])
        self._ep_start[i] = self._now
        ep = Episode(obs, act, rew, feats, terminated=terminated, terminal_obs=terminal_obs.copy())
        self.episodes.append(ep)
        self.curve.append(
            {"step": float(self.num_steps), **episode_returns(self.task, ep, self.oracle_weight)}
        )

    def last_steps(self, n: int) -> StepBatch:
        """The last ``n`` vector steps, each field shaped ``[n, n_envs, ...]``."""
        if n > min(self._now, self.keep_steps):
            raise ValueError(
                f"asked for {n} steps; {self._now} recorded, keep_steps {self.keep_steps}"
            )
        idx = np.arange(self._now - n, self._now) % self._cap
        obs, act, rew, _, term, term_obs, length = (buf[idx] for buf in self._bufs)
        return StepBatch(obs, act, rew, term > 0, term_obs, length)

    def recent_rollouts(self, n: int | None = None) -> Rollouts:
        """The last ``n`` finished episodes (all kept ones by default) as :class:`Rollouts`."""
        eps: Sequence[Episode] = list(self.episodes)[-n:] if n else list(self.episodes)
        return Rollouts.from_episodes(eps, self.task.feature_names)


def episode_returns(task: Task, ep: Episode, oracle_weight: float) -> dict[str, float]:
    """True env return, oracle R_H return, metric and outcome of one episode."""
    r_p = task.preference_reward(ep.features)
    return {
        "env_return": float(ep.env_reward.sum()),
        "oracle_return": float(ep.env_reward.sum() + oracle_weight * r_p.sum()),
        "preference_return": float(r_p.sum()),
        "metric": task.metric(ep.features),
        **task.episode_stats(ep.features, ep.env_reward, ep.terminated),
    }
