"""PPO steps/s: learned-reward relabelling (the ensemble) vs plain SB3 PPO on the env reward.

Same task settings (params.yaml's), same process, one torch thread, runs alternating so that
machine noise hits every variant alike. Variants: ``plain`` (SB3 PPO, env reward, VecNormalize
if the task uses it), ``learned`` (RelabelingPPO with the reward ensemble, float32) and, with
``--bfloat16``, ``learned-bf16`` (the ensemble's forward pass under bfloat16 autocast: what
``reward_model.bfloat16: true`` runs), both with the sweep's ``sweep.pessimism``. Prints
each run and each variant's ratio to ``plain`` (target >= 0.95), of the medians and of the
best runs (noise from other work on the machine only ever slows a run down).

    python benchmarks/throughput.py [--task lunar|hopper] [--bfloat16] [--steps 65536]
        [--repeats 2] [--params params.yaml]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from prefpipe.config import TaskConfig, load_params
from prefpipe.data import reward_input_dim
from prefpipe.reward_model import RewardEnsemble
from prefpipe.tasks import Task, get_task
from prefpipe.training import make_ppo, make_venv, seed_envs, set_single_thread
from prefpipe.wrappers import LearnedReward


def _plain(task: Task, cfg: TaskConfig, steps: int) -> float:
    venv: VecEnv = make_vec_env(lambda: task.make_env(cfg.env_kwargs), n_envs=cfg.ppo.n_envs)
    if cfg.ppo.normalize_obs:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
    model = make_ppo(venv, cfg.ppo, seed=0)
    seed_envs(venv, 0)
    t0 = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - t0)


def _learned(
    task: Task, cfg: TaskConfig, steps: int, ens: RewardEnsemble, pessimism: float, bf16: bool
) -> float:
    venv, rec = make_venv(task, cfg)
    model = make_ppo(venv, cfg.ppo, seed=0)
    seed_envs(venv, 0)
    model.reward_fn = LearnedReward(ens, pessimism, bfloat16=bf16)
    model.recorder = rec
    t0 = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="lunar", choices=["lunar", "hopper", "social_nav"])
    ap.add_argument("--steps", type=int, default=65536)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--bfloat16", action="store_true", help="also time the bfloat16 ensemble")
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args()
    set_single_thread()
    params = load_params(args.params)
    task = get_task(args.task)
    cfg = params.task_config(args.task)
    rm = params.reward_model
    env = task.make_env(cfg.env_kwargs)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]  # type: ignore[index]
    ens = RewardEnsemble(reward_input_dim(obs_dim, act_dim), rm.hidden, rm.ensemble_size)
    k = params.sweep.pessimism  # as the sweep runs it: absorbing steps pay mean - k std
    print(
        f"{args.task}  PPO: {cfg.ppo}\nreward model: ensemble {rm.ensemble_size} x {rm.hidden}, "
        f"pessimism {k}"
    )

    variants: dict[str, Callable[[], float]] = {
        "plain": lambda: _plain(task, cfg, args.steps),
        "learned": lambda: _learned(task, cfg, args.steps, ens, k, bf16=False),
    }
    if args.bfloat16:
        variants["learned-bf16"] = lambda: _learned(task, cfg, args.steps, ens, k, bf16=True)
    runs: dict[str, list[float]] = {name: [] for name in variants}
    for i in range(args.repeats):
        for name, run in variants.items():
            runs[name].append(run())
        print(f"repeat {i}: " + "   ".join(f"{n} {r[-1]:7.0f} steps/s" for n, r in runs.items()))
    base, best = float(np.median(runs["plain"])), float(np.max(runs["plain"]))
    for name, r in runs.items():
        ratio, best_ratio = float(np.median(r)) / base, float(np.max(r)) / best
        print(
            f"{name:>13}: {np.median(r):7.0f} steps/s  ratio to plain {ratio:.3f} (median), "
            f"{best_ratio:.3f} (best of {len(r)}, as timeit: machine noise only slows)  (>= 0.95)"
        )


if __name__ == "__main__":
    main()
