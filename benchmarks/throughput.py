"""PPO steps/s on LunarLander: learned-reward wrapper (ensemble of 3) vs plain SB3 on env reward.

Same PPO settings (the default profile's), same process, one torch thread, alternating runs so
that machine noise hits both. Prints each run and the ratio (target >= 0.95).

    python benchmarks/throughput.py [--steps 65536] [--repeats 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from stable_baselines3.common.env_util import make_vec_env

from prefpipe.config import load_params
from prefpipe.data import reward_input_dim
from prefpipe.reward_model import RewardEnsemble
from prefpipe.tasks import get_task
from prefpipe.training import make_ppo, make_venv, set_single_thread
from prefpipe.wrappers import LearnedReward


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=65536)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--params", default="profiles/default.yaml")
    args = ap.parse_args()
    set_single_thread()
    params = load_params(args.params)
    task = get_task("lunar")
    cfg = params.task_config("lunar")
    rm = params.reward_model
    print(f"PPO: {cfg.ppo}\nreward model: ensemble {rm.ensemble_size} x {rm.hidden}, tanh")

    def plain() -> float:
        venv = make_vec_env(lambda: task.make_env(cfg.env_kwargs), n_envs=cfg.ppo.n_envs, seed=0)
        model = make_ppo(venv, cfg.ppo, seed=0)
        t0 = time.perf_counter()
        model.learn(args.steps)
        return model.num_timesteps / (time.perf_counter() - t0)

    def learned() -> float:
        env = task.make_env()
        dim = reward_input_dim(env.observation_space.shape[0], env.action_space.shape[0])
        ens = RewardEnsemble(dim, rm.hidden, rm.ensemble_size)
        venv, rec = make_venv(task, cfg, seed=0)
        model = make_ppo(venv, cfg.ppo, seed=0)
        model.reward_fn, model.recorder = LearnedReward(ens), rec
        t0 = time.perf_counter()
        model.learn(args.steps)
        return model.num_timesteps / (time.perf_counter() - t0)

    p, q = [], []
    for i in range(args.repeats):
        p.append(plain())
        q.append(learned())
        print(f"repeat {i}: plain {p[-1]:7.0f} steps/s   learned-reward {q[-1]:7.0f} steps/s")
    print(f"plain SB3 PPO (env reward):         {np.median(p):7.0f} steps/s")
    print(f"PPO + learned reward (ensemble {rm.ensemble_size}): {np.median(q):7.0f} steps/s")
    print(f"ratio learned / plain: {np.median(q) / np.median(p):.3f}  (target >= 0.95)")


if __name__ == "__main__":
    main()
