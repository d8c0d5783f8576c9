"""Time to record 20 evaluation episodes per task (replay, scene, scalars, blueprint, write).

The evaluate stage records every episode, so this must stay a small share of a sweep item.
Episodes are random-action rollouts (LunarLander: gymnasium's heuristic lander, which flies a
few hundred steps, as trained policies do); the per-step cost extrapolates to longer episodes.

    PYTHONPATH=. OMP_NUM_THREADS=1 .venv/bin/python benchmarks/recording_speed.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from prefpipe.data import Episode
from prefpipe.recording import record_episodes
from prefpipe.tasks import Task, get_task


def rollouts(task: Task, n: int) -> list[Episode]:
    from gymnasium.envs.box2d.lunar_lander import heuristic

    out = []
    for i in range(n):
        env = task.make_env()
        env.action_space.seed(i)
        obs, _ = env.reset(seed=i)
        rows = []
        done = terminated = False
        while not done:
            if task.name == "lunar":
                act = np.asarray(heuristic(env.unwrapped, obs), np.float32)
            else:
                act = env.action_space.sample()
            nxt, r, terminated, truncated, info = env.step(act)
            rows.append((obs, act, r, info))
            obs, done = nxt, bool(terminated or truncated)
        env.close()
        o = np.array([r[0] for r in rows], np.float32)
        out.append(
            Episode(
                o,
                np.array([r[1] for r in rows], np.float32),
                np.array([r[2] for r in rows], np.float32),
                task.features(o, [r[3] for r in rows]),
                bool(terminated),
            )
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    print(f"{'task':<11} {'steps':>6} {'record s':>9} {'us/step':>8} {'MiB':>6}")
    for name in ("lunar", "hopper", "social_nav"):
        task = get_task(name)
        eps = rollouts(task, args.episodes)
        steps = sum(len(e.act) for e in eps)
        extra = [{"learned_reward": np.zeros(len(e.act), np.float32)} for e in eps]
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "rec.rrd"
            t0 = time.perf_counter()
            record_episodes(task, eps, path, f"bench-{name}", extra, env_seeds=range(args.episodes))
            dt = time.perf_counter() - t0
            size = path.stat().st_size / 2**20
        print(f"{name:<11} {steps:>6} {dt:>9.2f} {1e6 * dt / steps:>8.0f} {size:>6.1f}")


if __name__ == "__main__":
    main()
