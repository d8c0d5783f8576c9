"""Step 2 (sample_rollouts): episodes of a saved policy with the features oracle and metric need."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from prefpipe.audit import ending
from prefpipe.config import Params, TaskConfig
from prefpipe.data import Episode, Rollouts
from prefpipe.pipeline.items import resolve_task
from prefpipe.policy_io import load_policy
from prefpipe.tasks import Task
from prefpipe.training import make_venv, set_single_thread


class HeldNoise:
    """Standard normal noise, a new draw every ``hold`` steps of an episode (``reset`` at its
    start). With ``hold`` 1 it is ``rng.standard_normal`` at every step."""

    def __init__(self, seed: int, hold: int) -> None:
        if hold < 1:
            raise ValueError(f"noise_hold = {hold}: must be >= 1")
        self.rng, self.hold, self.step = np.random.default_rng(seed), hold, 0
        self.draw = np.zeros(0)

    def reset(self) -> None:
        self.step = 0

    def __call__(self, shape: tuple[int, ...]) -> np.ndarray:
        if self.step % self.hold == 0:
            self.draw = self.rng.standard_normal(shape)
        self.step += 1
        return self.draw


def run_policy(
    task: Task,
    cfg: TaskConfig,
    policy_dir: Path | None,
    episodes: int,
    seed: int,
    deterministic: bool,
    action_noise: float = 0.0,
    noise_hold: int = 1,
) -> list[Episode]:
    """Episodes of a saved policy (``policy_dir`` None: uniformly random actions), one env,
    episode i reset with seed ``seed + i``; ``action_noise`` > 0 adds Gaussian noise of that std
    to every action (drawn from ``seed``, a new draw every ``noise_hold`` steps of an episode),
    clipped to the action space."""
    set_single_thread()
    venv, rec = make_venv(task, cfg, n_envs=1)
    noise = HeldNoise(seed, noise_hold)
    if policy_dir is None:
        space = venv.action_space
        space.seed(seed)

        def act(obs: np.ndarray) -> np.ndarray:
            return np.asarray([space.sample()])
    else:
        model = load_policy(policy_dir, venv, training=False)

        low, high = venv.action_space.low, venv.action_space.high  # type: ignore[attr-defined]

        def act(obs: np.ndarray) -> np.ndarray:
            a = model.predict(obs, deterministic=deterministic)[0]
            if action_noise:
                a = np.clip(a + action_noise * noise(a.shape), low, high)
                a = a.astype(np.float32)  # what is stored is exactly what the env got
            return a

    out: list[Episode] = []
    for i in range(episodes):
        venv.seed(seed + i)
        obs = venv.reset()
        noise.reset()
        finished = len(rec.curve)  # grows by one per episode (rec.episodes is bounded)
        while len(rec.curve) == finished:
            obs, _, _, _ = venv.step(act(np.asarray(obs)))
        out.append(rec.episodes[-1])
    venv.close()
    return out


def run_policy_batch(
    task: Task,
    cfg: TaskConfig,
    policy_dir: Path | None,
    episodes: int,
    seed: int,
    deterministic: bool,
) -> list[Episode]:
    """Episodes of a saved policy (``policy_dir`` None: uniformly random actions) stepped side
    by side: ``episodes`` envs in one VecEnv, env i reset with seed ``seed + i`` and its first
    episode kept, so the policy is asked once per step for all of them.

    The same start states as :func:`run_policy`'s episodes, but not bit-for-bit its episodes
    (batched inference rounds differently; random and sampled actions are drawn in another
    order): the audit's held-out episodes use it, where speed matters and nothing else is
    compared with them. Envs whose episode has ended keep stepping (their steps are discarded)
    until the last one ends.
    """
    set_single_thread()
    venv, rec = make_venv(task, cfg, n_envs=episodes)
    if policy_dir is None:
        space = venv.action_space
        space.seed(seed)

        def act(obs: np.ndarray) -> np.ndarray:
            return np.stack([space.sample() for _ in range(episodes)])
    else:
        model = load_policy(policy_dir, venv, training=False)

        def act(obs: np.ndarray) -> np.ndarray:
            return model.predict(obs, deterministic=deterministic)[0]

    venv.seed(seed)  # DummyVecEnv: env i gets seed + i at the reset below
    obs = venv.reset()
    out: list[Episode | None] = [None] * episodes
    while any(ep is None for ep in out):
        obs, _, dones, _ = venv.step(act(np.asarray(obs)))
        done_idx = np.flatnonzero(dones)
        # The recorder has just appended these envs' episodes, in env order as ``dones`` is.
        ended = list(rec.episodes)[len(rec.episodes) - len(done_idx) :]
        for i, ep in zip(done_idx, ended, strict=True):
            if out[i] is None:
                out[i] = ep
    venv.close()
    return [ep for ep in out if ep is not None]


def sample_rollouts(
    params: Params, task_name: str, policy_dir: Path, out_path: Path
) -> dict[str, Any]:
    """Step 2: a dataset of pi_beta's episodes with the features oracle and metric need."""
    rt = resolve_task(params, task_name)
    task, cfg = rt.task, rt.cfg
    r = params.rollouts
    eps: list[Episode] = []
    endings: dict[str, dict[str, float]] = {}
    for j, noise in enumerate(r.action_noise):  # level j resets with seeds seed + j * episodes + i
        part = run_policy(
            task,
            cfg,
            policy_dir,
            r.episodes,
            r.seed + j * r.episodes,
            r.deterministic,
            noise,
            cfg.noise_hold,
        )
        kinds = [ending(task, ep) for ep in part]
        endings[f"noise_{noise}"] = {k: kinds.count(k) / len(kinds) for k in sorted(set(kinds))}
        eps += part
    rollouts = Rollouts.from_episodes(eps, task.feature_names)
    rollouts.save(out_path)
    return {
        "episodes": rollouts.n_episodes,
        "steps": len(rollouts.env_reward),
        "mean_length": float(rollouts.length.mean()),
        "terminated": float(rollouts.terminated.mean()),
        "endings": endings,
    }
