"""Raw throughput of the social navigation env on one core: prints steps/s.

Target: >= 3,000 steps/s with 5 humans and 16 rays. Random actions (drawn beforehand), reset on
episode end (resets are counted in the time). Reports the bare class and the env from
``gymnasium.make`` (TimeLimit, OrderEnforcing and the passive env checker wrappers). Run with::

    PYTHONPATH=. .venv/bin/python benchmarks/social_nav_env_speed.py

Measured on the 2-core dev box (other core busy): about 4,950 steps/s raw, 4,800 via make.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from prefpipe.envs import SOCIAL_NAV_ID
from prefpipe.envs.social_nav import SocialNavEnv


def steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> float:
    """Steps/s of ``env`` under uniformly random actions, resets included."""
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, 3)).astype(np.float32)
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--n-humans", type=int, default=5)
    parser.add_argument("--n-rays", type=int, default=16)
    args = parser.parse_args()
    kwargs = {"n_humans": args.n_humans, "n_rays": args.n_rays}
    steps_per_second(SocialNavEnv(**kwargs), 2_000)  # warm-up
    raw = steps_per_second(SocialNavEnv(**kwargs), args.steps)
    made = steps_per_second(gym.make(SOCIAL_NAV_ID, **kwargs), args.steps)
    print(f"SocialNavEnv {kwargs}: {raw:,.0f} steps/s raw, {made:,.0f} steps/s via gymnasium.make")


if __name__ == "__main__":
    main()
