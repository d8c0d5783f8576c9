"""Reward models as the stages build and load them from params."""

from __future__ import annotations

from pathlib import Path

from prefpipe.config import Params
from prefpipe.pipeline.items import ResolvedTask
from prefpipe.reward_model import RewardEnsemble
from prefpipe.wrappers import LearnedReward, RewardFn

REWARD_BETA_FILE = "reward_beta.pt"
"""In a baseline folder: the tanh baseline reward model R^_beta."""


def new_model(params: Params, rt: ResolvedTask, seed: int) -> RewardEnsemble:
    """A new reward ensemble for a task (``reward_model.ending``: its ending counts as one
    segment of ``segment_length`` steps, or per absorbing step)."""
    rm = params.reward_model
    ending = rt.cfg.segment_length if rm.ending == "transition" else 0
    return RewardEnsemble(rt.input_dim, rm.hidden, rm.ensemble_size, seed=seed, ending_steps=ending)


def load_reward(path: Path, rt: ResolvedTask) -> RewardEnsemble:
    """A saved reward ensemble, checked against the task's input width."""
    return RewardEnsemble.load(path, rt.input_dim)


def learned_reward_fn(rt: ResolvedTask, path: Path, bfloat16: bool = False) -> RewardFn:
    """A saved tanh reward model as a reward function (see :class:`LearnedReward`)."""
    return LearnedReward(load_reward(path, rt), bfloat16=bfloat16)
