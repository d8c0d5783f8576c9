"""PPO training: the baseline pi_beta and the Omega policies bootstrapped from it.

Both use one loop (:func:`train_with_preferences`), the paper's steps top to bottom: train PPO for
a while on the current reward, cut uniformly random segment pairs from the latest rollouts, ask
the oracle, refit the reward model, repeat until the step budget is spent.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from prefpipe.config import OnlineConfig, PPOConfig, RewardModelConfig, TaskConfig
from prefpipe.data import Rollouts, Segments
from prefpipe.oracle import PreferenceSource
from prefpipe.pairs import Pairing, Selection, make_queries, query_segments, select_pairs, take
from prefpipe.reward_model import FitResult, RewardEnsemble, fit_reward_model
from prefpipe.tasks import Task
from prefpipe.wrappers import RecordingVecEnv, RewardFn

log = logging.getLogger(__name__)


def set_single_thread() -> None:
    """One torch thread: measured fastest on 2 cores for these small nets."""
    torch.set_num_threads(1)


def make_venv(
    task: Task,
    cfg: TaskConfig,
    *,
    n_envs: int | None = None,
    oracle_weight: float = 1.0,
) -> tuple[VecEnv, RecordingVecEnv]:
    """Builds ``n_envs`` Monitor-wrapped envs in one process, wrapped for reward and recording.

    The envs are not seeded here: :func:`seed_envs` does that, once, after the model exists.

    Returns:
        The env to hand PPO (VecNormalize on top if the task asks for it) and the recording
        wrapper inside it.
    """
    n = n_envs or cfg.ppo.n_envs

    def make() -> Any:
        return Monitor(task.make_env(cfg.env_kwargs))

    dummy = DummyVecEnv([make] * n)
    spec = dummy.envs[0].spec
    rec = RecordingVecEnv(
        dummy,
        task,
        oracle_weight=oracle_weight,
        keep_steps=cfg.ppo.n_steps,
        horizon=spec.max_episode_steps if spec else None,
    )
    venv: VecEnv = rec
    if cfg.ppo.normalize_obs:
        venv = VecNormalize(rec, norm_obs=True, norm_reward=False)
    return venv, rec


class RelabelingPPO(PPO):
    """SB3 PPO that trains on ``reward_fn`` instead of the env reward.

    After each rollout is collected, the rewards of all its steps are recomputed in one batched
    call from the recorder's raw observations and actions (terminal steps also get the absorbing
    reward of every step left to the time limit; see :mod:`prefpipe.data`), and returns and
    advantages are recomputed. SB3's timeout bootstrap (gamma * V(terminal obs), added to the
    reward of a truncated step) is kept: the buffer's reward minus the env reward is that term.
    """

    reward_fn: RewardFn | None = None
    recorder: RecordingVecEnv | None = None

    def _excluded_save_params(self) -> list[str]:
        # Wall-clock fields out too, so the same seed gives byte-identical zips (and DVC hashes).
        return [
            *super()._excluded_save_params(),
            "reward_fn",
            "recorder",
            "start_time",
            "ep_info_buffer",
            "ep_success_buffer",
        ]

    def collect_rollouts(
        self, env: VecEnv, callback: Any, rollout_buffer: Any, n_rollout_steps: int
    ) -> bool:
        ok = super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        if not ok or self.reward_fn is None:
            return ok
        assert self.recorder is not None, "RelabelingPPO needs its recorder"
        steps = self.recorder.last_steps(n_rollout_steps)
        new_r = steps.rewards(self.reward_fn, self.gamma, self.recorder.horizon)
        rollout_buffer.rewards += new_r - steps.env_reward
        with torch.no_grad():
            last_obs = np.asarray(self._last_obs)
            values = self.policy.predict_values(obs_as_tensor(last_obs, self.device))
        rollout_buffer.compute_returns_and_advantage(
            last_values=values, dones=self._last_episode_starts
        )
        return True


def make_ppo(venv: VecEnv, ppo: PPOConfig, seed: int) -> RelabelingPPO:
    """SB3 PPO with the task's hyperparameters (actor and critic 128-128 by default, paper V-A)."""
    return RelabelingPPO(
        "MlpPolicy",
        venv,
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        learning_rate=ppo.learning_rate,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        ent_coef=ppo.ent_coef,
        clip_range=ppo.clip_range,
        policy_kwargs={"net_arch": list(ppo.net_arch)},
        seed=seed,
        device="cpu",
        verbose=0,
    )


@dataclass
class PreferenceLearner:
    """The reward model being learned online, its labelled queries and its fit history."""

    model: RewardEnsemble
    source: PreferenceSource
    config: RewardModelConfig
    k: int
    end_fraction: float = 0.0
    """Share of segments drawn from windows holding a terminated episode's end (``queries``)."""
    tail_fraction: float = 0.0
    """Share of queries of a tail window against a live one (``queries``)."""
    pairing: Pairing = "uniform"
    episode_uniform: bool = False
    candidates: int = 1
    """> 1: label the ``n`` best pairs (by ``selection``) of ``candidates * n`` random ones."""
    selection: Selection = "uniform"
    seg_a: list[Segments] = field(default_factory=list)
    seg_b: list[Segments] = field(default_factory=list)
    labels: list[np.ndarray] = field(default_factory=list)
    history: list[dict[str, float]] = field(default_factory=list)

    @property
    def n_queries(self) -> int:
        return sum(len(lab) for lab in self.labels)

    def add(self, seg_a: Segments, seg_b: Segments, labels: np.ndarray) -> None:
        self.seg_a.append(seg_a)
        self.seg_b.append(seg_b)
        self.labels.append(labels)

    def query(self, rollouts: Rollouts, n: int, rng: np.random.Generator) -> None:
        """Cuts ``n`` segment pairs from ``rollouts`` (random, or the ``n`` that ``selection``
        scores highest of ``candidates * n`` random ones) and labels them."""
        q = make_queries(
            rollouts,
            self.k,
            n * self.candidates,
            1,
            rng,
            0,
            self.end_fraction,
            self.pairing,
            self.episode_uniform,
            self.tail_fraction,
        )
        a, b = query_segments(rollouts, q, self.k)
        if self.selection != "uniform":
            keep = select_pairs(self.model, a, b, n, self.selection)
            a, b = take(a, keep), take(b, keep)
        self.add(a, b, self.source.label(a, b, rng))

    def fit(self, rng: np.random.Generator, epochs: int, normalize: bool, step: int) -> FitResult:
        a = _cat(self.seg_a)
        b = _cat(self.seg_b)
        res = fit_reward_model(
            self.model,
            a,
            b,
            np.concatenate(self.labels),
            self.config,
            rng,
            epochs=epochs,
            normalize=normalize,
        )
        self.history.append(
            {
                "step": float(step),
                "queries": float(self.n_queries),
                "train_accuracy": res.train_accuracy,
                "val_accuracy": res.val_accuracy,
                "loss": res.train_loss,
            }
        )
        return res


def _cat(segs: list[Segments]) -> Segments:
    return Segments(
        *(
            np.concatenate([getattr(s, f) for s in segs])
            for f in ("obs_act", "mask", "env_reward", "features")
        )
    )


def warmup_critic(model: PPO, steps: int) -> None:
    """Trains only the value function for ``steps`` env steps on the model's current reward
    (the actor's parameters frozen): bootstrapping from a critic fitted to another reward must
    not steer the first actor updates."""
    if steps <= 0:
        return
    pol = model.policy
    actor = [*pol.mlp_extractor.policy_net.parameters(), *pol.action_net.parameters()]
    if isinstance(getattr(pol, "log_std", None), torch.nn.Parameter):
        actor.append(pol.log_std)
    saved = [p.requires_grad for p in actor]
    for p in actor:
        p.requires_grad_(False)
        p.grad = None
    try:
        model.learn(total_timesteps=steps, reset_num_timesteps=False, progress_bar=False)
    finally:
        for p, r in zip(actor, saved, strict=True):
            p.requires_grad_(r)


def collect_episodes(
    model: PPO,
    venv: VecEnv,
    rec: RecordingVecEnv,
    min_steps: int,
    deterministic: bool = False,
) -> None:
    """Steps ``venv`` with ``model``'s policy until ``min_steps`` steps of finished episodes
    have been recorded (no learning). Counted on ``rec.curve`` (every finished episode), not on
    ``rec.episodes``, which keeps only the latest ones: Hopper's random episodes are so short
    that those never hold ``min_steps`` steps."""
    obs = venv.reset()
    first = len(rec.curve)
    while sum(c["length"] for c in rec.curve[first:]) < min_steps:
        action, _ = model.predict(np.asarray(obs), deterministic=deterministic)
        obs, _, _, _ = venv.step(action)


def train_with_preferences(
    model: PPO,
    rec: RecordingVecEnv,
    total_steps: int,
    learner: PreferenceLearner | None,
    online: OnlineConfig,
    rng: np.random.Generator,
    progress: Callable[[str], None] = print,
) -> dict[str, float]:
    """Trains ``model`` for ``total_steps``, refitting ``learner`` online if it is given.

    Every ``online.update_every_steps`` steps, ``online.queries_per_update`` new queries are cut
    from the latest finished episodes, labelled by the learner's source and the reward model is
    warm-start refitted, until ``online.max_queries`` queries exist.

    Every row of ``rec.curve`` gets ``queries``: how many labelled queries the learner held
    while that episode ran (0 without a learner), so curves can be read against queries used.

    Returns:
        Timing figures: seconds spent in PPO and in reward fitting.
    """
    t_ppo = t_fit = 0.0
    start = model.num_timesteps
    done = 0
    online_on = learner is not None and online.enabled
    stamped = 0

    def stamp() -> None:  # each finished episode: the labelled queries that existed meanwhile
        nonlocal stamped
        for c in rec.curve[stamped:]:
            c["queries"] = float(learner.n_queries if learner else 0)
        stamped = len(rec.curve)

    stamp()
    # PPO learns in whole rollouts of n_steps * n_envs, so chunks (and the budget) round up.
    chunk = online.update_every_steps if online_on else max(total_steps // 10, 1)
    while done < total_steps:
        n = min(chunk, total_steps - done)
        t0 = time.perf_counter()
        model.learn(total_timesteps=n, reset_num_timesteps=False, progress_bar=False)
        t_ppo += time.perf_counter() - t0
        done = model.num_timesteps - start
        stamp()
        curve = rec.curve[-20:]
        msg = f"  step {done:>8d}/{total_steps}"
        if curve:
            msg += (
                f"  env_return {np.mean([c['env_return'] for c in curve]):8.1f}"
                f"  metric {np.mean([c['metric'] for c in curve]):6.2f}"
                f"  len {np.mean([c['length'] for c in curve]):6.0f}"
            )
        if learner and online_on and learner.n_queries < online.max_queries and rec.episodes:
            t0 = time.perf_counter()
            n_new = min(online.queries_per_update, online.max_queries - learner.n_queries)
            if n_new > 0:
                learner.query(rec.recent_rollouts(), n_new, rng)
            msg += f"  queries {learner.n_queries}"
            res = learner.fit(rng, learner.config.refit_epochs, normalize=False, step=done)
            msg += f"  val_acc {res.val_accuracy:.2f}"
            t_fit += time.perf_counter() - t0
        progress(msg)
    return {"ppo_seconds": t_ppo, "fit_seconds": t_fit}


def seed_envs(venv: VecEnv, seed: int) -> None:
    """Seeds env i with ``1000 * seed + i`` (used at the next reset), so the envs of two run
    seeds never share a random stream (up to 1000 envs).

    The one place prefpipe seeds envs. Call it after the model is built or loaded: SB3 seeds the
    envs with its own seed (``seed + i``) when it builds a model, which this then replaces.
    """
    venv.seed(1000 * seed)
