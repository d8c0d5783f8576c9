"""The sections of ``params.yaml``: one frozen pydantic model each.

:class:`prefpipe.config.Params` joins them (and checks what spans sections); import them from
:mod:`prefpipe.config`, which re-exports every one. What each model refuses is in its field
annotations and validators; :mod:`prefpipe.validation` turns a failure into one line.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal, Self

from pydantic import model_validator

from prefpipe.validation import (
    GE0,
    GE1,
    GT0,
    UNIT,
    UNIT_CO,
    UNIT_OC,
    Float,
    Section,
    Seq,
    Sizes,
    check,
    rule,
)

__all__ = [
    "AuditConfig",
    "BaselineConfig",
    "EvaluateConfig",
    "HumanConfig",
    "LabelConfig",
    "OnlineConfig",
    "PPOConfig",
    "QueriesConfig",
    "ReportConfig",
    "RewardModelConfig",
    "RolloutsConfig",
    "ScratchConfig",
    "SweepConfig",
    "TaskConfig",
    "TeacherConfig",
]


class PPOConfig(Section):
    """Stable-Baselines3 PPO hyperparameters of one task."""

    n_envs: Annotated[int, GE1]
    n_steps: Annotated[int, GE1]
    batch_size: Annotated[int, GE1]
    n_epochs: Annotated[int, GE1]
    learning_rate: Annotated[Float, GT0]
    gamma: Annotated[Float, UNIT_OC]
    gae_lambda: Annotated[Float, UNIT_OC]
    ent_coef: Annotated[Float, GE0]
    clip_range: Float
    net_arch: Sizes
    normalize_obs: bool
    """Wrap the env in VecNormalize (observations only; rewards are never normalized)."""


class TaskConfig(Section):
    """Per-task settings: budgets, PPO, segments, the oracle's preference term, who labels."""

    ppo: PPOConfig
    baseline_steps: Annotated[int, GE0]
    sweep_steps: Annotated[int, GE0]
    segment_length: Annotated[int, rule(lambda v: v >= 2, "must be >= 2")]
    preference_weight: Float
    """Weight of R_p in the oracle's R_H = R_beta + preference_weight * R_p."""
    tie_threshold: Annotated[Float, GE0]
    """The oracle answers (0.5, 0.5) when the two segments' R_H sums differ by less than this."""
    clip_fps: Annotated[Float, GT0]
    """Env steps per second of the query clips: a segment of k steps plays for k / clip_fps s."""
    clip_every: Annotated[int, GE1]
    """The query clips show every n-th step (at clip_fps / n frames a second): rendering, not
    physics, is their cost."""
    noise_hold: Annotated[int, GE1]
    """sample_rollouts holds each action-noise draw for this many steps (1: a fresh draw every
    step). Noise drawn per step averages out over a segment, so a segment-long hold is what lets
    the labels see what an action dimension is worth
    (research/experiments/social-nav-2026-12-16.md)."""
    env_kwargs: dict[str, Any]
    baseline_reward: Literal["env", "estimated"]
    """How pi_beta is trained. ``env``: PPO on the env reward R_beta (R^_beta fitted on the side).
    ``estimated``: PPO on R^_beta, learned online from a 0%-error oracle on R_beta (the paper's
    choice for Hopper and LunarLander)."""
    label_source: Literal["oracle", "human"]
    """``oracle``: the synthetic oracle labels every query. ``human``: the answers imported from
    ``data/human/<task>/*.csv`` (MTurk batch results or the local labelling page) are the labels,
    and the sweep collects no oracle queries online."""
    filmstrip_every: Annotated[int, GE1]
    """The report's filmstrips (paper Figs. 4-5) show every k-th step of an evaluation episode."""


class OnlineConfig(Section):
    """Schedule for collecting oracle queries on the policy's own rollouts while it trains."""

    enabled: bool
    queries_per_update: Annotated[int, GE0]
    update_every_steps: Annotated[int, GE1]
    max_queries: Annotated[int, GE0]
    """Cap on all labelled queries, the initial ones included."""
    selection: Literal["uniform", "disagreement", "entropy"]
    """Which pairs get labelled. ``uniform``: random pairs. ``disagreement``: of ``candidates``
    times as many random pairs, those whose p(a > b) the ensemble's members disagree on most
    (Christiano et al. 2017). ``entropy``: those whose ensemble-mean p(a > b) is nearest 1/2
    (B-Pref's entropy sampling)."""
    candidates: Annotated[int, GE1]
    """k: with ``disagreement`` or ``entropy``, pairs drawn per pair labelled (>= 2); 1 with
    ``uniform``."""

    @model_validator(mode="after")
    def _candidates_fit_the_selection(self) -> Self:
        k, sel = self.candidates, self.selection
        if sel == "uniform":
            check(k == 1, "candidates", k, "must be 1 with selection 'uniform'")
        else:
            check(k >= 2, "candidates", k, f"must be >= 2 with selection {sel!r}")
        return self


class BaselineConfig(Section):
    """Stage 1: how pi_beta is trained (the reward it trains on is per task; the run seed, one of
    ``seeds``, seeds PPO, the envs and the queries)."""

    initial_queries: Annotated[int, GE1]
    """Queries labelled on the random initial policy's rollouts before the first PPO update."""
    online: OnlineConfig
    tail_fraction: Annotated[Float, UNIT_CO]
    """Share of this run's queries that pit a terminated episode's tail window against a live
    window at the same step (:mod:`prefpipe.pairs`). 0 in params.yaml: with per-step absorbing
    rewards it taught LunarLander's R^_beta that a wreck beats flying (research: estimated-tail);
    with ``reward_model.ending: transition`` a tail window earns 0 and 0.2 set the live
    reward's level against it (research: ending-transition-tail, ending-tail-gamma)."""

    @model_validator(mode="after")
    def _queries_fit_the_cap(self) -> Self:
        q, m = self.initial_queries, self.online.max_queries
        check(q <= m, "initial_queries", q, f"must be <= online.max_queries ({m})")
        return self


class ScratchConfig(BaselineConfig):
    """The paper's Q3: PPO from a random policy on R^_H alone, learned online from the teacher
    ``label.teacher`` (Christiano et al. 2017), for ``task.<name>.baseline_steps`` env steps."""

    tasks: Seq[str]
    """Tasks with a from-scratch run (one per run seed), a subset of ``tasks``; [] runs none."""


class RewardModelConfig(Section):
    """Reward models R^ (both R^_beta and R^_H): an ensemble of tanh MLPs."""

    hidden: Sizes
    ensemble_size: Annotated[int, GE1]
    epochs: Annotated[int, GE1]
    refit_epochs: Annotated[int, GE1]
    """Epochs of each warm-started refit during online query collection."""
    batch_size: Annotated[int, GE1]
    """Queries per gradient step."""
    learning_rate: Annotated[Float, GT0]
    weight_decay: Float
    val_fraction: Annotated[Float, UNIT_CO]
    noise_prob: Annotated[Float, UNIT_CO]
    """Chance that an answer is uniformly random, in the Bradley-Terry likelihood."""
    beta_refit_queries: Annotated[int, GE0]
    """fit_reward refits R^_beta on this many error-free queries of the rollouts (0: none). With
    ``task.<name>.baseline_reward: env`` train_baseline fits no R^_beta, and fit_reward fits it
    from scratch on these queries (then at least 1)."""
    seed: int
    ending: Literal["absorbing", "transition"]
    """Where a learned reward pays for an episode's ending. ``absorbing``: its value on the
    absorbing state, on every step to the time limit. ``transition``: that value times the
    segment length, once, on the terminal transition; the absorbing steps pay 0, as the env's."""
    bfloat16: bool
    """Relabel PPO's rollouts (train_baseline on R^_beta, sweep, scratch) with the ensemble's
    matmuls in bfloat16: about 3x faster on CPUs with bfloat16 units (AMX, AVX512-BF16),
    slower on others; rewards move by up to about 1e-3, so results are not bit-identical with
    float32's. Fits, the audit and evaluation stay float32."""


class RolloutsConfig(Section):
    """Stage 2: episodes of pi_beta to cut queries from."""

    episodes: Annotated[int, GE1]
    """Episodes per action-noise level."""
    seed: int
    deterministic: bool
    """Take the policy's mean action (True) or sample it (False) for a more varied dataset."""
    action_noise: Annotated[
        Seq[Float], rule(lambda t: len(t) >= 1 and all(v >= 0 for v in t), "list values >= 0")
    ]
    """Std of Gaussian noise added to pi_beta's actions, one set of ``episodes`` per value
    (clipped to the action space): noisier episodes end in crashes and falls as well, so the
    queries show every kind of ending."""


class QueriesConfig(Section):
    """Stage 3: uniformly random segment pairs, split into rounds."""

    n_queries: Annotated[int, GE1]
    rounds: int
    seed: int
    end_fraction: Annotated[Float, UNIT_CO]
    """Share of segments drawn from windows that hold a terminated episode's last step (every
    query the pipeline cuts, online ones included)."""
    tail_fraction: Annotated[Float, UNIT_CO]
    """Share of queries that pit a terminated episode's tail window (wholly absorbing) against a
    window with real steps at the same step (:mod:`prefpipe.pairs`): the queries cut from
    pi_beta's rollouts (make_queries, fit_reward's R^_beta) and the sweep's online ones; runs from
    a random policy (train_baseline, scratch) draw none. 0 draws exactly the queries of a
    pipeline without it."""
    pairing: Literal["uniform", "same_time"]
    """``same_time``: the second segment of a query starts at the same step as the first."""
    episode_uniform: bool
    """Draw each episode equally often (then a window in it) instead of each window."""

    @model_validator(mode="after")
    def _rounds_in_range(self) -> Self:
        n = self.n_queries
        check(1 <= self.rounds <= n, "rounds", self.rounds, f"must be in [1, n_queries={n}]")
        return self


_BETA = rule(lambda v: v is None or v > 0, "must be > 0, or null for a perfectly rational teacher")
_EQUAL = rule(lambda v: v is None or v >= 0, "must be >= 0, or null for the task's tie_threshold")


class TeacherConfig(Section):
    """A simulated teacher (B-Pref, Lee et al. 2021) on R_H = R_beta + w R_p: see
    :mod:`prefpipe.teachers`. ``skip`` and ``equal`` are fractions of the return margin (the mean
    R_H return of a segment of the rollouts)."""

    beta: Annotated[Float | None, _BETA]
    """Stochastic: prefers a with probability sigmoid(beta * (R(a) - R(b))); null: rational."""
    gamma: Annotated[Float, UNIT_OC]
    """Myopic: step k of an H-step segment weighs gamma^(H-1-k) in its choice."""
    mistake: Annotated[Float, UNIT_CO]
    """Probability of flipping a strict answer (the paper's oracle: 10%)."""
    skip: Annotated[Float, GE0]
    """Answers (0, 0) when both returns are below skip x margin (0: never skips)."""
    equal: Annotated[Float | None, _EQUAL]
    """Answers (0.5, 0.5) when the returns differ by less than equal x |margin|; null: by less
    than the task's ``tie_threshold`` (absolute, as the paper's oracle)."""


class LabelConfig(Section):
    """Stage 4: the simulated teachers (who labels is per task: ``label_source``)."""

    seed: int
    teacher: str
    """The teacher whose answers train R^_H (and answer online queries) with the oracle."""
    teachers: dict[str, TeacherConfig]
    """Every teacher labels the same queries; the label metrics and Table II compare them."""

    @model_validator(mode="after")
    def _teacher_is_listed(self) -> Self:
        names = sorted(self.teachers)
        check(len(names) >= 1, "teachers", {}, "list at least one teacher")
        for name in names:
            why = "teacher names are lower-case letters, digits and _ (they name metrics keys)"
            check(re.fullmatch(r"[a-z][a-z0-9_]*", name) is not None, "teachers", name, why)
        why = f"must be one of label.teachers ({', '.join(names)})"
        check(self.teacher in self.teachers, "teacher", self.teacher, why)
        return self


class HumanConfig(Section):
    """Human studies: query clips, MTurk HITs, and how imported answers become labels."""

    aggregate: Literal["majority", "mean"]
    """How several workers' answers to one query become one label."""
    render_rounds: Annotated[
        Seq[int], rule(lambda t: all(r >= 0 for r in t), "rounds are numbered from 0")
    ]
    """Rounds of the query table whose clips and HIT files are produced."""
    base_url: str
    """Where you will host the clips for MTurk; the HIT input CSV builds the clip URLs from it."""
    instructions: str
    seed: int
    """The run seed whose queries people label (one of ``seeds``); the other seeds' queries
    are other segments, so they keep the synthetic oracle."""


class SweepConfig(Section):
    """Stage 6: policies bootstrapped from pi_beta for each Omega."""

    online: OnlineConfig
    """With the synthetic oracle: more queries on the item's own rollouts while it trains, on top
    of the label stage's queries (the paper: 20 every 20k steps up to 300 in all)."""
    standardize: bool
    """Scale each learned reward to mean 0, std 1 on the rollouts' real steps before Omega
    weights them, so that Omega means what it says whatever their offsets and spreads."""
    critic_warmup_steps: Annotated[int, GE0]
    """Env steps of value-function-only training on the new reward before the actor moves (the
    critic of pi_beta knows another reward)."""


class EvaluateConfig(Section):
    """Stage 7: fixed-seed evaluation episodes."""

    episodes: Annotated[int, GE1]
    """Episodes per policy, episode i reset with seed ``seed + i``; all go into its recording."""
    seed: int
    deterministic: bool


class AuditConfig(Section):
    """The learned-reward audit (fit_reward): held-out episodes of a random policy, pi_beta and
    pi_beta with sampled actions, on which each learned reward is checked."""

    episodes: Annotated[int, GE1]
    """Episodes per policy."""
    seed: int
    """Episode i of run seed s resets with ``seed + 1000 * s + i`` (apart from evaluate's)."""
    pairs: Annotated[int, GE0]
    """Fresh segment pairs of those episodes on which R^_H is compared with the error-free
    oracle (drawn as ``queries`` draws them); 0: none."""


class ReportConfig(Section):
    """The report's queries-to-L table (issue 10): L, the level a sweep curve must reach."""

    queries_level: Annotated[Float, UNIT_OC]
    """L: this share of the Omega_H = 1 policy's metric gain over pi_beta."""
    queries_keep: Annotated[Float, UNIT]
    """At L, the curve must also keep this share of pi_beta's env return."""
    queries_window: Annotated[int, GE1]
    """Episodes of the rolling means on the training curves."""
