"""The sweep's baseline term: the reward pi_beta was trained on, standardized on its rollouts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prefpipe.config import params_from_dict
from prefpipe.pipeline.items import resolve_task
from prefpipe.pipeline.models import new_model
from prefpipe.pipeline.sweep import baseline_term, standardized
from prefpipe.wrappers import EnvReward, LearnedReward, Standardized


def _params(smoke_dict: dict, baseline_reward: str):
    smoke_dict["task"]["lunar"]["baseline_reward"] = baseline_reward
    return params_from_dict(smoke_dict)


def test_env_baseline_sweeps_on_the_env_reward_itself(smoke_dict: dict, tmp_path: Path) -> None:
    params = _params(smoke_dict, "env")
    fn = baseline_term(params, resolve_task(params, "lunar"), tmp_path / "absent.pt")
    assert isinstance(fn, EnvReward)  # R^_beta is not read at all
    r = np.array([1.0, -2.0, 3.0], np.float32)
    np.testing.assert_array_equal(fn(np.zeros((3, 8)), np.zeros((3, 2)), r), r)


def test_estimated_baseline_sweeps_on_r_beta_hat(smoke_dict: dict, tmp_path: Path) -> None:
    smoke_dict["reward_model"]["bfloat16"] = True  # not the default: it must reach R^_beta
    params = _params(smoke_dict, "estimated")
    rt = resolve_task(params, "lunar")
    model = new_model(params, rt, seed=0)
    model.save(tmp_path / "rb.pt", meta={"task": "lunar", "kind": "beta"})
    fn = baseline_term(params, rt, tmp_path / "rb.pt")
    assert isinstance(fn, LearnedReward)
    assert fn.bfloat16 is True


def test_standardized_uses_the_rollouts_env_rewards(rollouts) -> None:
    std = standardized(EnvReward(), rollouts)
    assert isinstance(std, Standardized)
    assert std.mean == pytest.approx(float(rollouts.env_reward.mean()), rel=1e-5)
    z = std(rollouts.obs, rollouts.act, rollouts.env_reward)
    assert abs(float(z.mean())) < 1e-5 and float(z.std()) == pytest.approx(1.0, rel=1e-4)
    # The env pays 0 after the end; standardized, every absorbing step pays -mean / std, as
    # every real step is shifted by the same -mean / std (no policy ranks differently).
    absorbing = std.absorbing(rollouts.obs[:2])
    np.testing.assert_allclose(absorbing, -std.mean / std.std, rtol=1e-5)
