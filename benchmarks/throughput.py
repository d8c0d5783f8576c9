"""PPO steps/s: learned-reward relabelling (the ensemble) vs plain SB3 PPO on the env reward.

Same task settings (params.yaml's), one torch thread, every run in a fresh process (runs in one
process drift: allocator and cache state carry over), variants alternating so that machine noise
hits each alike. Variants:

- ``plain``: SB3 PPO on the env reward (VecNormalize if the task uses it);
- ``relabel``: :class:`prefpipe.training.RelabelingPPO` doing all of the sweep's relabelling
  work (the recorder, the ensemble on every step, the absorbing reward of terminal steps, the
  returns recomputed) but handing PPO the env reward back, so it trains on exactly plain's
  trajectories. Its ratio to ``plain`` is the cost of prefpipe's code; the final policy's
  checksum equal to plain's shows the trajectories were the same (issue 9's target: >= 0.95);
- ``learned``: trains on the (untrained, random) ensemble's reward, as a sweep policy does. Its
  policy behaves otherwise than plain's (episodes of other lengths, other contacts), so its
  ratio mixes the code's cost with the env's cost of that behaviour: the episode counts show it;
- ``learned-bf16`` (``--bfloat16``): ``learned`` with the ensemble under bfloat16 autocast
  (``reward_model.bfloat16: true``); slower than float32 on CPUs without bfloat16 units.

Prints each run and each variant's ratio to ``plain`` of the medians and of the best runs (noise
from other work on the machine only slows a run).

    python benchmarks/throughput.py [--task lunar|hopper|social_nav|all] [--bfloat16]
        [--steps 65536] [--repeats 3] [--params params.yaml]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from prefpipe.config import load_params
from prefpipe.data import reward_input_dim
from prefpipe.reward_model import RewardEnsemble
from prefpipe.tasks import get_task
from prefpipe.training import make_ppo, make_venv, seed_envs, set_single_thread
from prefpipe.wrappers import LearnedReward, RewardFn

VARIANTS = ("plain", "relabel", "learned")


class _EnvRewardBack:
    """``fn`` computed on every step and every absorbing state, the env reward returned: the
    relabelling's whole cost with plain PPO's training (absorbing steps pay the env's 0)."""

    def __init__(self, fn: RewardFn):
        self.fn = fn

    def __call__(self, obs: np.ndarray, act: np.ndarray, env_reward: np.ndarray) -> np.ndarray:
        self.fn(obs, act, env_reward)
        return env_reward

    def absorbing(self, terminal_obs: np.ndarray) -> np.ndarray:
        self.fn.absorbing(terminal_obs)
        return np.zeros(len(terminal_obs), dtype=np.float32)

    def ending(self, terminal_obs: np.ndarray) -> np.ndarray:
        self.fn.ending(terminal_obs)
        return np.zeros(len(terminal_obs), dtype=np.float32)


def _episodes(venv: VecEnv) -> int:
    inner = venv
    while not isinstance(inner, DummyVecEnv):
        inner = inner.venv  # type: ignore[attr-defined]
    monitors: list[Monitor] = inner.envs  # type: ignore[assignment]
    return sum(len(env.get_episode_lengths()) for env in monitors)


def _run(task_name: str, params_path: str, variant: str, steps: int) -> dict[str, Any]:
    """One timed run, in its own process."""
    set_single_thread()
    params = load_params(params_path)
    task, cfg = get_task(task_name), params.task_config(task_name)
    if variant == "plain":
        venv: VecEnv = DummyVecEnv(
            [lambda: Monitor(task.make_env(cfg.env_kwargs))] * cfg.ppo.n_envs
        )
        if cfg.ppo.normalize_obs:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        model = make_ppo(venv, cfg.ppo, seed=0)
    else:
        env = task.make_env(cfg.env_kwargs)
        obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]  # type: ignore[index]
        rm = params.reward_model
        ens = RewardEnsemble(reward_input_dim(obs_dim, act_dim), rm.hidden, rm.ensemble_size)
        venv, rec = make_venv(task, cfg)
        model = make_ppo(venv, cfg.ppo, seed=0)
        fn = LearnedReward(ens, bfloat16=variant == "learned-bf16")
        model.reward_fn = _EnvRewardBack(fn) if variant == "relabel" else fn
        model.recorder = rec
    seed_envs(venv, 0)
    t0 = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - t0
    with torch.no_grad():
        checksum = float(sum(p.double().sum() for p in model.policy.parameters()))
    return {
        "steps_per_s": model.num_timesteps / seconds,
        "episodes": _episodes(venv),
        "checksum": checksum,
    }


def _bench(task_name: str, args: argparse.Namespace) -> None:
    params = load_params(args.params)
    cfg, rm = params.task_config(task_name), params.reward_model
    print(
        f"\n{task_name}  PPO: {cfg.ppo}\nreward model: ensemble {rm.ensemble_size} x {rm.hidden}, "
        f"{args.steps} steps a run"
    )
    variants = [*VARIANTS, *(["learned-bf16"] if args.bfloat16 else [])]
    runs: dict[str, list[dict[str, Any]]] = {v: [] for v in variants}
    ctx = mp.get_context("spawn")
    for i in range(args.repeats):
        for v in variants:
            with ctx.Pool(1) as pool:
                runs[v].append(pool.apply(_run, (task_name, args.params, v, args.steps)))
        print(
            f"repeat {i}: "
            + "   ".join(f"{v} {r[-1]['steps_per_s']:6.0f}" for v, r in runs.items())
            + "  steps/s"
        )
    speed = {v: [run["steps_per_s"] for run in r] for v, r in runs.items()}
    base, best = float(np.median(speed["plain"])), float(np.max(speed["plain"]))
    plain_sum = runs["plain"][0]["checksum"]
    for v, r in runs.items():
        same = "same as plain" if r[0]["checksum"] == plain_sum else "differs from plain"
        print(
            f"{v:>13}: {np.median(speed[v]):6.0f} steps/s  ratio to plain "
            f"{np.median(speed[v]) / base:.3f} (median), {np.max(speed[v]) / best:.3f} (best of "
            f"{len(r)})  episodes {r[0]['episodes']}, final policy {same}"
        )
    print("target: relabel >= 0.95 x plain (the relabelling's cost on plain's trajectories)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="all", choices=["lunar", "hopper", "social_nav", "all"])
    ap.add_argument("--steps", type=int, default=65536)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--bfloat16", action="store_true", help="also time the bfloat16 ensemble")
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args()
    for task_name in ["lunar", "hopper"] if args.task == "all" else [args.task]:
        _bench(task_name, args)


if __name__ == "__main__":
    main()
