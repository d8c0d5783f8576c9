"""Learnability check: SB3 PPO on ``prefpipe/SocialNav-v0`` with the baseline reward R_beta.

Trains PPO (SB3 defaults except a 128x128 MlpPolicy, as in the paper) on 4 ``DummyVecEnv``
copies with one torch thread, prints the learning curve (return, success and collision rates
of the last 100 training episodes), then evaluates the deterministic policy on fresh seeds:
fraction of episodes reaching both goals, and fraction with any collision.

Target: >= 80% success, < 10% collisions within 1M steps. Run with::

    PYTHONPATH=. .venv/bin/python benchmarks/social_nav_ppo.py --steps 1000000

Measured with the env defaults, seed 0, 200 eval episodes (dev box, one core): 300k steps ->
97.5% success, 2.5% collisions (235 s); 1M steps -> 97% success, 2% collisions (790 s). With
``--env-kwargs '{"observe_goal": true}'``, 300k steps -> 99.5% success, 0.5% collisions.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import deque
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from prefpipe.envs import SOCIAL_NAV_ID


class CurveCallback(BaseCallback):
    """Prints return / success / collision rates of the last 100 episodes every ``every`` steps."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = every
        self.next_print = every
        self.returns: deque[float] = deque(maxlen=100)
        self.success: deque[float] = deque(maxlen=100)
        self.collided: deque[float] = deque(maxlen=100)
        self.lengths: deque[int] = deque(maxlen=100)
        self.any_collision: np.ndarray | None = None
        self.start = time.perf_counter()
        self.curve: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals["infos"]
        dones = self.locals["dones"]
        if self.any_collision is None:
            self.any_collision = np.zeros(len(infos))
        for i, (info, done) in enumerate(zip(infos, dones, strict=True)):
            self.any_collision[i] = max(self.any_collision[i], info.get("collision", 0.0))
            if done:
                ep = info.get("episode", {})
                self.returns.append(float(ep.get("r", np.nan)))
                self.lengths.append(int(ep.get("l", 0)))
                self.success.append(float(info.get("success", 0.0)))
                self.collided.append(float(self.any_collision[i]))
                self.any_collision[i] = 0.0
        if self.num_timesteps >= self.next_print:
            self.next_print += self.every
            row = {
                "steps": float(self.num_timesteps),
                "return": float(np.mean(self.returns)) if self.returns else float("nan"),
                "success": float(np.mean(self.success)) if self.success else float("nan"),
                "collision": float(np.mean(self.collided)) if self.collided else float("nan"),
                "ep_len": float(np.mean(self.lengths)) if self.lengths else float("nan"),
                "fps": self.num_timesteps / (time.perf_counter() - self.start),
            }
            self.curve.append(row)
            print(
                f"steps {row['steps']:>9.0f}  return {row['return']:7.2f}  "
                f"success {row['success']:.2f}  collision {row['collision']:.2f}  "
                f"ep_len {row['ep_len']:6.1f}  fps {row['fps']:5.0f}",
                flush=True,
            )
        return True


def evaluate(model: PPO, env_kwargs: dict[str, Any], episodes: int, seed: int) -> dict[str, float]:
    """Deterministic-policy rollouts on seeds ``seed .. seed + episodes - 1``."""
    import gymnasium as gym

    env = gym.make(SOCIAL_NAV_ID, **env_kwargs)
    success, collided, lengths, returns = [], [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done, hit, total, steps = False, 0.0, 0.0, 0
        info: dict[str, Any] = {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            hit = max(hit, info["collision"])
            total += float(reward)
            steps += 1
            done = terminated or truncated
        success.append(info["success"])
        collided.append(hit)
        lengths.append(steps)
        returns.append(total)
    env.close()
    return {
        "success_rate": float(np.mean(success)),
        "collision_rate": float(np.mean(collided)),
        "mean_length": float(np.mean(lengths)),
        "mean_return": float(np.mean(returns)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="training timesteps")
    parser.add_argument("--n-envs", type=int, default=4)
    parser.add_argument("--n-steps", type=int, default=2048, help="PPO rollout length per env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--print-every", type=int, default=20_000)
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON dict for make")
    parser.add_argument("--save", default="", help="optional path for the trained model zip")
    args = parser.parse_args()

    torch.set_num_threads(1)
    venv = make_vec_env(
        SOCIAL_NAV_ID,
        n_envs=args.n_envs,
        seed=args.seed,
        vec_env_cls=DummyVecEnv,
        env_kwargs=args.env_kwargs,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        seed=args.seed,
        device="cpu",
        verbose=0,
        policy_kwargs={"net_arch": {"pi": [128, 128], "vf": [128, 128]}},
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=CurveCallback(args.print_every))
    train_s = time.perf_counter() - start
    if args.save:
        model.save(args.save)
    result = evaluate(model, args.env_kwargs, args.eval_episodes, seed=1_000_000)
    result.update(train_steps=float(args.steps), train_wall_s=train_s)
    print("final eval:", json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
