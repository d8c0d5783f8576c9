"""One function per pipeline stage: what each DVC stage computes, given params and paths.

The stage files in ``stages/`` only parse options, call one of these and time it. Every random
choice takes its seed from params, so the same params give the same artifacts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from prefpipe.config import Omega, Params, TaskConfig
from prefpipe.data import (
    LABEL_COLUMNS,
    DataError,
    Episode,
    Rollouts,
    join_labels,
    make_queries,
    query_segments,
    read_table,
    reward_input_dim,
    write_table,
)
from prefpipe.io import atomic_path, write_json, write_tsv
from prefpipe.oracle import SyntheticOracle
from prefpipe.reward_model import RewardEnsemble, fit_reward_model
from prefpipe.tasks import Task, get_task
from prefpipe.training import (
    PreferenceLearner,
    collect_episodes,
    load_policy,
    make_ppo,
    make_venv,
    save_policy,
    seed_envs,
    set_single_thread,
    train_with_preferences,
)
from prefpipe.wrappers import (
    LearnedReward,
    RewardFn,
    Scalarized,
    episode_returns,
)

QUERY_COLUMNS = ("query_id", "round", "episode_a", "start_a", "episode_b", "start_b")
POLICY_FILE = "policy.zip"
REWARD_BETA_FILE = "reward_beta.pt"
REWARD_HUMAN_FILE = "reward_human.pt"


def _new_model(params: Params, input_dim: int, seed: int) -> RewardEnsemble:
    rm = params.reward_model
    return RewardEnsemble(input_dim, rm.hidden, rm.ensemble_size, seed=seed)


def _input_dim(task: Task, cfg: TaskConfig) -> int:
    env = task.make_env(cfg.env_kwargs)
    try:
        obs_dim = int(np.prod(env.observation_space.shape or ()))
        act_dim = int(np.prod(env.action_space.shape or ()))
    finally:
        env.close()
    return reward_input_dim(obs_dim, act_dim)


def oracle_for(task: Task, params: Params, *, baseline: bool) -> SyntheticOracle:
    """The 0%-error heuristic on R_beta (``baseline``) or the simulated human on R_H."""
    cfg = params.task_config(task.name)
    if baseline:
        return SyntheticOracle(task, preference_weight=0.0, error_rate=0.0, tie_threshold=0.0)
    return SyntheticOracle(
        task,
        preference_weight=cfg.preference_weight,
        error_rate=params.label.error_rate,
        tie_threshold=cfg.tie_threshold,
    )


# --- 1. train_baseline --------------------------------------------------------------------


def train_baseline(
    params: Params,
    task_name: str,
    out_dir: Path,
    curve_path: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Step 1: pi_beta, and the tanh baseline reward model R^_beta.

    ``estimated`` (the paper's choice for Hopper and LunarLander): PPO trains on R^_beta, learned
    online from a 0%-error oracle on R_beta. ``env``: PPO trains on R_beta itself, while the same
    oracle labels segments of its training episodes, and R^_beta is fitted on them at the end.
    Either way the sweep mixes two tanh models of the same scale, as the paper requires.
    Writes ``policy.zip`` and ``reward_beta.pt`` into ``out_dir``.
    """
    set_single_thread()
    task = get_task(task_name)
    cfg = params.task_config(task_name)
    bl = params.baseline
    rng = np.random.default_rng(bl.seed)
    r_beta = _new_model(params, _input_dim(task, cfg), bl.seed)
    learner = PreferenceLearner(
        r_beta, oracle_for(task, params, baseline=True), params.reward_model, cfg.segment_length
    )
    estimated = bl.reward == "estimated"
    venv, rec = make_venv(task, cfg, bl.seed, oracle_weight=cfg.preference_weight)
    model = make_ppo(venv, cfg.ppo, bl.seed)
    seed_envs(venv, bl.seed)
    model.reward_fn, model.recorder = (LearnedReward(r_beta) if estimated else None), rec
    # Label segments of the initial (random) policy's rollouts first; with ``estimated`` fit
    # R^_beta on them before the first PPO update, then alternate PPO and refits.
    collect_episodes(model, venv, rec, min_steps=bl.initial_queries * cfg.segment_length)
    learner.query(rec.recent_rollouts(), bl.initial_queries, rng)
    if estimated:
        learner.fit(rng, params.reward_model.epochs, normalize=True, step=0)
    rec.curve.clear()
    rec.num_steps = 0
    timing = train_with_preferences(
        model, rec, cfg.baseline_steps, learner, bl.online, rng, progress, refit=estimated
    )
    if not estimated:
        t0 = time.perf_counter()
        learner.fit(rng, params.reward_model.epochs, normalize=True, step=model.num_timesteps)
        timing["fit_seconds"] += time.perf_counter() - t0
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(model, venv, tmp / POLICY_FILE)
        learner.model.save(tmp / REWARD_BETA_FILE, meta={"task": task_name, "kind": "beta"})
        write_tsv(learner.history, tmp / "reward_fits.tsv")
    write_tsv(_curve_rows(rec.curve), curve_path)
    last_fit = {k: v for k, v in learner.history[-1].items() if k != "step"}
    return {
        "steps": int(model.num_timesteps),
        "reward": bl.reward,
        **timing,
        **_tail_stats(rec.curve),
        "reward_model": {
            "queries": learner.n_queries,
            **{f"final_{k}": v for k, v in last_fit.items()},
        },
    }


def _curve_rows(curve: list[dict[str, float]]) -> list[dict[str, float]]:
    keys = ("step", "env_return", "oracle_return", "metric", "length")
    return [{k: c[k] for k in keys} for c in curve]


def _tail_stats(curve: list[dict[str, float]], n: int = 50) -> dict[str, float]:
    tail = curve[-n:]
    if not tail:
        return {}
    return {
        f"last{n}_{k}": float(np.mean([c[k] for c in tail]))
        for k in ("env_return", "metric", "length")
    }


# --- 2. sample_rollouts -------------------------------------------------------------------


def run_policy(
    task: Task, cfg: TaskConfig, policy_path: Path, episodes: int, seed: int, deterministic: bool
) -> list[Episode]:
    """Episodes of a saved policy, one env, episode i reset with seed ``seed + i``."""
    set_single_thread()
    venv, rec = make_venv(task, cfg, seed, n_envs=1)
    model = load_policy(policy_path, venv, training=False)
    out: list[Episode] = []
    for i in range(episodes):
        venv.seed(seed + i)
        obs = venv.reset()
        finished = len(rec.curve)  # grows by one per episode (rec.episodes is bounded)
        while len(rec.curve) == finished:
            action, _ = model.predict(np.asarray(obs), deterministic=deterministic)
            obs, _, _, _ = venv.step(action)
        out.append(rec.episodes[-1])
    venv.close()
    return out


def sample_rollouts(
    params: Params, task_name: str, policy_path: Path, out_path: Path
) -> dict[str, Any]:
    """Step 2: a dataset of pi_beta's episodes with the features oracle and metric need."""
    task = get_task(task_name)
    cfg = params.task_config(task_name)
    r = params.rollouts
    eps = run_policy(task, cfg, policy_path, r.episodes, r.seed, r.deterministic)
    rollouts = Rollouts.from_episodes(eps, task.feature_names)
    rollouts.save(out_path)
    return {
        "episodes": rollouts.n_episodes,
        "steps": len(rollouts.env_reward),
        "mean_length": float(rollouts.length.mean()),
        "terminated": float(rollouts.terminated.mean()),
    }


# --- 3. make_queries ----------------------------------------------------------------------


def build_queries(
    params: Params, task_name: str, rollouts_path: Path, out_path: Path
) -> dict[str, Any]:
    """Step 3: uniformly random segment pairs with stable ids, split into rounds."""
    cfg = params.task_config(task_name)
    q = params.queries
    rollouts = Rollouts.load(rollouts_path)
    table = make_queries(
        rollouts, cfg.segment_length, q.n_queries, q.rounds, np.random.default_rng(q.seed)
    )
    write_table(table, out_path)
    return {"queries": len(table), "rounds": q.rounds}


def load_queries(path: Path) -> pd.DataFrame:
    """The queries table, its index columns checked to be whole numbers >= 0 (a hand-edited
    table gets the file, row and column of its first bad cell)."""
    df = read_table(path, QUERY_COLUMNS)
    header = 1 if path.suffix != ".parquet" else 0  # CSV rows count from the header line
    for col in QUERY_COLUMNS:
        values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values) | (values < 0) | (values != np.round(values))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DataError(
                f"{path}: row {i + 1 + header}: {col} = {df[col].iloc[i]!r}: must be a whole "
                "number >= 0"
            )
        df[col] = values.astype(np.int64)
    return df


# --- 4. label (and the human-study stages around it) --------------------------------------

LABELS_FILE = "labels.parquet"
"""In a label stage's output folder: the labels the reward model is fitted on."""


def render_queries(
    params: Params, task_name: str, rollouts_path: Path, queries_path: Path, out_dir: Path
) -> dict[str, Any]:
    """Both clips of every query in ``human.render_rounds``, replayed from the stored seeds and
    actions (so a clip shows exactly the stored segment)."""
    from prefpipe.clips import render_query_clips

    task = get_task(task_name)
    cfg = params.task_config(task_name)
    rollouts = Rollouts.load(rollouts_path)
    queries = load_queries(queries_path)
    chosen = queries[queries["round"].isin(params.human.render_rounds)]
    with atomic_path(out_dir) as tmp:
        paths = render_query_clips(
            task,
            rollouts,
            chosen,
            cfg.segment_length,
            params.rollouts.seed,
            tmp,
            cfg.clip_fps,
            cfg.env_kwargs,
        )
    return {
        "clips": len(paths),
        "queries": len(chosen),
        "rounds": list(params.human.render_rounds),
        "clip_seconds": cfg.segment_length / cfg.clip_fps,
    }


def export_hits(
    params: Params, task_name: str, queries_path: Path, out_dir: Path
) -> dict[str, Any]:
    """MTurk HIT input CSVs (one per rendered round) and the HIT HTML template."""
    from prefpipe.hits import write_hit_input_csv, write_hit_template

    queries = load_queries(queries_path)
    rows = {}
    with atomic_path(out_dir) as tmp:
        tmp.mkdir()
        for r in params.human.render_rounds:
            rows[f"round{r}"] = write_hit_input_csv(
                queries, params.human.base_url, task_name, r, tmp / f"round{r}.csv"
            )
        write_hit_template(tmp / "hit_template.html", params.human.instructions)
    return {"hits": rows}


def label_queries(
    params: Params,
    task_name: str,
    rollouts_path: Path,
    queries_path: Path,
    human_dir: Path,
    out_dir: Path,
) -> dict[str, Any]:
    """Step 4: the labels the reward model learns from, and everything to compare them.

    Writes into ``out_dir``: ``oracle.parquet`` (the synthetic oracle R_H = R_beta + w R_p with
    its error rate and ties), ``heuristic.parquet`` (the same oracle without errors: what people
    are compared with), ``human.parquet`` and ``answers.parquet`` (answers imported from every CSV
    in ``human_dir``, aggregated per query), ``rejects.csv`` (every input row that was not
    accepted, with its file, line and reason), and ``labels.parquet``: the oracle's or the
    humans' labels, as ``label.source`` says.
    """
    from prefpipe.mturk import import_answers

    task = get_task(task_name)
    cfg = params.task_config(task_name)
    rollouts = Rollouts.load(rollouts_path)
    queries = load_queries(queries_path)
    a, b = query_segments(rollouts, queries, cfg.segment_length)
    oracle = oracle_for(task, params, baseline=False)
    noisy = oracle.label(a, b, np.random.default_rng(params.label.seed))
    clean = replace(oracle, error_rate=0.0).label(a, b, np.random.default_rng(params.label.seed))

    def table(labels: np.ndarray, source: str) -> pd.DataFrame:
        return pd.DataFrame(
            {
                "query_id": queries["query_id"],
                "pref_a": labels[:, 0],
                "pref_b": labels[:, 1],
                "source": source,
                "return_a": oracle.returns(a),
                "return_b": oracle.returns(b),
            }
        )

    csvs = sorted(human_dir.glob("*.csv")) if human_dir.is_dir() else []
    imported = import_answers(csvs, queries, task_name, params.human.aggregate)
    human = imported.labels
    if params.label.source == "human":
        if human.empty:
            raise DataError(
                f"{human_dir}: label.source is 'human' but no accepted answer was "
                f"found in {len(csvs)} CSV file(s); see the rejects file, or import "
                "MTurk batch results here"
            )
        used = human[["query_id", "pref_a", "pref_b"]].assign(source="human")
    else:
        used = table(noisy, "oracle")
    with atomic_path(out_dir) as tmp:
        tmp.mkdir()
        write_table(table(noisy, "oracle"), tmp / "oracle.parquet")
        write_table(table(clean, "heuristic"), tmp / "heuristic.parquet")
        write_table(human, tmp / "human.parquet")
        write_table(imported.answers, tmp / "answers.parquet")
        imported.rejects.to_csv(tmp / "rejects.csv", index=False)
        write_table(used, tmp / LABELS_FILE)
    return {
        "labels": len(used),
        "source": params.label.source,
        "ties": int((used["pref_a"] == 0.5).sum()),
        "human_files": len(csvs),
        "human_rows": imported.n_rows,
        "human_accepted": len(imported.answers),
        "human_rejected": len(imported.rejects),
        "human_queries": len(human),
    }


def agreement(params: Params, task_name: str, labels_dir: Path) -> dict[str, Any]:
    """Step 9: people vs the error-free heuristic on the same queries, with the one-sided
    proportions Z-test against p0 = 1 - label.error_rate (paper Sec. V-C)."""
    from prefpipe.agreement import agreement_metrics

    human = read_table(labels_dir / "human.parquet", ("query_id", "pref_a", "pref_b"))
    if human.empty:
        return {"human_queries": 0}
    heuristic = read_table(labels_dir / "heuristic.parquet", ("query_id", "pref_a", "pref_b"))
    answers = read_table(labels_dir / "answers.parquet", ("query_id", "WorkerId"))
    out = agreement_metrics(human, heuristic, params.label.error_rate, answers)
    out["human_queries"] = len(human)
    return out


def load_labelled(
    params: Params, task_name: str, rollouts_path: Path, queries_path: Path, labels_path: Path
) -> tuple[Rollouts, pd.DataFrame]:
    rollouts = Rollouts.load(rollouts_path)
    queries = load_queries(queries_path)
    labels = read_table(labels_path, LABEL_COLUMNS)
    return rollouts, join_labels(queries, labels, labels_path)


# --- 5. fit_reward ------------------------------------------------------------------------


def fit_human_reward(
    params: Params,
    task_name: str,
    rollouts_path: Path,
    queries_path: Path,
    labels_path: Path,
    out_path: Path,
) -> dict[str, Any]:
    """Step 5: R^_H, an ensemble of tanh MLPs fitted with the Bradley-Terry loss."""
    set_single_thread()
    cfg = params.task_config(task_name)
    rollouts, joined = load_labelled(params, task_name, rollouts_path, queries_path, labels_path)
    a, b = query_segments(rollouts, joined, cfg.segment_length)
    labels = joined[["pref_a", "pref_b"]].to_numpy(dtype=np.float32)
    model = _new_model(params, rollouts.input_dim, params.reward_model.seed)
    res = fit_reward_model(
        model,
        a,
        b,
        labels,
        params.reward_model,
        np.random.default_rng(params.reward_model.seed),
        epochs=params.reward_model.epochs,
    )
    model.save(out_path, meta={"task": task_name, "kind": "human", "queries": len(labels)})
    return {
        "queries": len(labels),
        "train_accuracy": res.train_accuracy,
        "val_accuracy": res.val_accuracy,
        "n_val": res.n_val,
        "train_loss": res.train_loss,
        **reward_sign_stats(model, rollouts),
    }


def reward_sign_stats(model: RewardEnsemble, rollouts: Rollouts) -> dict[str, float]:
    """How a learned reward would pay living on vs. ending an episode.

    The per-step mean of R^ on real steps against its mean on the absorbing states of the
    terminated episodes: PPO compares living on (the first) with ending the episode and earning
    the second until the time limit.
    """
    fn = LearnedReward(model)
    r = fn(rollouts.obs, rollouts.act, rollouts.env_reward)
    out = {"reward_mean": float(r.mean()), "reward_positive_share": float((r > 0).mean())}
    if rollouts.terminated.any():
        out["absorbing_reward_mean"] = float(
            fn.absorbing(rollouts.terminal_obs[rollouts.terminated]).mean()
        )
    return out


# --- 6. sweep -----------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepItem:
    task: str
    omega: Omega
    seed: int


def train_sweep_policy(
    params: Params,
    item: SweepItem,
    baseline_dir: Path,
    reward_human: Path,
    rollouts_path: Path,
    queries_path: Path,
    labels_path: Path,
    out_dir: Path,
    curve_path: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Step 6: PPO bootstrapped from pi_beta on Omega_beta R^_beta + Omega_H R^_H.

    With the synthetic oracle and Omega_H > 0, new queries are cut from this policy's own
    rollouts and R^_H is refitted as it trains (``sweep.online``).
    """
    set_single_thread()
    task = get_task(item.task)
    cfg = params.task_config(item.task)
    rng = np.random.default_rng([item.seed, round(item.omega.human * 1e6)])
    r_human = RewardEnsemble.load(reward_human, _input_dim(task, cfg))
    baseline_fn = baseline_reward_fn(params, item.task, baseline_dir)
    reward_fn = Scalarized(item.omega.beta, item.omega.human, baseline_fn, LearnedReward(r_human))
    venv, rec = make_venv(task, cfg, seed=item.seed, oracle_weight=cfg.preference_weight)
    model = load_policy(baseline_dir / POLICY_FILE, venv)
    model.reward_fn, model.recorder = reward_fn, rec
    model.set_random_seed(item.seed)
    seed_envs(venv, item.seed)
    learner = None
    online = params.sweep.online
    if params.label.source == "oracle" and online.enabled and item.omega.human > 0:
        learner = PreferenceLearner(
            r_human,
            oracle_for(task, params, baseline=False),
            params.reward_model,
            cfg.segment_length,
        )
        rollouts, joined = load_labelled(
            params, item.task, rollouts_path, queries_path, labels_path
        )
        a, b = query_segments(rollouts, joined, cfg.segment_length)
        learner.add(a, b, joined[["pref_a", "pref_b"]].to_numpy(dtype=np.float32))
    start_steps = model.num_timesteps
    timing = train_with_preferences(model, rec, cfg.sweep_steps, learner, online, rng, progress)
    with atomic_path(out_dir) as tmp:  # the folder appears whole or not at all
        save_policy(model, venv, tmp / POLICY_FILE)
        r_human.save(tmp / REWARD_HUMAN_FILE, meta={"task": item.task, "kind": "human"})
    write_tsv(_curve_rows(rec.curve), curve_path)
    return {
        "steps": int(model.num_timesteps - start_steps),
        **timing,
        **_tail_stats(rec.curve),
        "queries": learner.n_queries if learner else 0,
    }


def baseline_reward_fn(params: Params, task_name: str, baseline_dir: Path) -> RewardFn:
    """R^_beta, the baseline stage's tanh reward model."""
    task = get_task(task_name)
    dim = _input_dim(task, params.task_config(task_name))
    return LearnedReward(RewardEnsemble.load(baseline_dir / REWARD_BETA_FILE, dim))


# --- 7. evaluate --------------------------------------------------------------------------


def evaluate_policy(
    params: Params,
    item: SweepItem,
    policy_dir: Path,
    baseline_dir: Path,
    reward_human: Path,
    recording_path: Path | None,
) -> dict[str, Any]:
    """Step 7: fixed-seed episodes; true, oracle and learned returns, the metric, outcomes."""
    from prefpipe.recording import record_episodes

    task = get_task(item.task)
    cfg = params.task_config(item.task)
    ev = params.evaluate
    eps = run_policy(task, cfg, policy_dir / POLICY_FILE, ev.episodes, ev.seed, ev.deterministic)
    # The Pareto view needs one yardstick for every policy: the fit_reward stage's R^_H (each
    # sweep item refits its own copy online, which would make J_H incomparable across Omegas).
    r_human = RewardEnsemble.load(reward_human, _input_dim(task, cfg))
    r_beta = baseline_reward_fn(params, item.task, baseline_dir)
    horizon = _horizon(task, cfg)
    per_ep = []
    learned: list[dict[str, np.ndarray]] = []
    for ep in eps:
        row = episode_returns(task, ep, cfg.preference_weight)
        series = {}
        for name, fn in (("learned_human", LearnedReward(r_human)), ("learned_baseline", r_beta)):
            r = fn(ep.obs, ep.act, ep.env_reward)
            series[f"{name}_reward"] = r
            row[f"{name}_return"] = learned_return(fn, ep, horizon)
        learned.append(series)
        per_ep.append(row)
    df = pd.DataFrame(per_ep)
    result: dict[str, Any] = {f"{c}_mean": float(df[c].mean()) for c in df.columns}
    result.update(
        {f"{c}_std": float(df[c].std(ddof=0)) for c in ("env_return", "oracle_return", "metric")}
    )
    # The metric pooled over all evaluation steps, as the paper's ratio of time steps.
    result["metric"] = task.metric(np.concatenate([ep.features for ep in eps]))
    result["episodes"] = len(eps)
    result["omega_beta"], result["omega_human"], result["seed"] = (
        item.omega.beta,
        item.omega.human,
        item.seed,
    )
    if recording_path is not None and ev.record_episodes:
        n = ev.record_episodes
        record_episodes(
            task,
            eps[:n],
            recording_path,
            f"{item.task}-wH{item.omega.human}-s{item.seed}",
            learned[:n],
        )
    return result


def _horizon(task: Task, cfg: TaskConfig) -> int | None:
    env = task.make_env(cfg.env_kwargs)
    try:
        return env.spec.max_episode_steps if env.spec else None
    finally:
        env.close()


def learned_return(fn: RewardFn, ep: Episode, horizon: int | None) -> float:
    """Undiscounted return of a learned reward over an episode in the fixed-horizon view: a
    terminated episode earns the absorbing reward for every step left to the time limit."""
    total = float(fn(ep.obs, ep.act, ep.env_reward).sum())
    if ep.terminated and horizon is not None and ep.terminal_obs is not None:
        left = max(horizon - len(ep.env_reward), 0)
        total += left * float(fn.absorbing(ep.terminal_obs[None])[0])
    return total


def sweep_item(task: str, omega_beta: float, omega_human: float, seed: int) -> SweepItem:
    """A validated sweep item from CLI values (an Omega whose parts do not sum to 1 fails)."""
    from prefpipe.config import ParamsError

    try:
        omega = Omega(omega_beta, omega_human)
    except ParamsError as err:
        raise ParamsError(f"--omega-beta/--omega-human: {err}") from None
    return SweepItem(task, omega, seed)


def timed(fn: Callable[..., dict[str, Any]], *args: Any, **kwargs: Any) -> dict[str, Any]:
    """Runs one stage function and adds its wall time."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    out["wall_seconds"] = round(time.perf_counter() - t0, 2)
    return out


def write_stage_metrics(metrics: dict[str, Any], path: Path) -> None:
    write_json(_finite(metrics), path)


def _finite(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj
