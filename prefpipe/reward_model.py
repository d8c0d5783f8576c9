"""Reward models R^ and the Bradley-Terry preference loss (paper eq. 3-4).

A reward model is an ensemble of MLPs on (observation, action) with a tanh output (paper Sec.
V-A: hidden 256-256-256), so R^_beta and R^_H live on the same [-1, 1] scale and can be mixed by
Omega. The members' weights are stacked and run as batched matmuls, so one forward pass of a
three-member ensemble costs about what one member costs: this matters in the PPO step loop.
"""

from __future__ import annotations

import io
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from prefpipe.config import RewardModelConfig
from prefpipe.data import DataError, Segments
from prefpipe.io import atomic_path


class RewardEnsemble(nn.Module):
    """``E`` tanh MLPs evaluated together; the reward is the members' mean."""

    input_mean: torch.Tensor
    input_std: torch.Tensor

    def __init__(
        self,
        input_dim: int,
        hidden: tuple[int, ...],
        ensemble_size: int,
        seed: int = 0,
        ending_steps: int = 0,
    ):
        super().__init__()
        self.input_dim = input_dim
        self.hidden = tuple(hidden)
        self.ensemble_size = ensemble_size
        self.ending_steps = ending_steps
        """0: the output on the absorbing state is paid on every absorbing step (to the time
        limit). ``n`` > 0: it is paid once, times ``n``, on the terminal transition, and the
        absorbing steps after it pay 0 (see :func:`step_weights`)."""
        gen = torch.Generator().manual_seed(seed)
        sizes = [input_dim, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = 1 / math.sqrt(fan_in)  # nn.Linear's default init, per member
            w = (torch.rand(ensemble_size, fan_in, fan_out, generator=gen) * 2 - 1) * bound
            b = (torch.rand(ensemble_size, 1, fan_out, generator=gen) * 2 - 1) * bound
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))
        self.register_buffer("input_mean", torch.zeros(input_dim))
        self.register_buffer("input_std", torch.ones(input_dim))

    def set_normalization(self, x: np.ndarray) -> None:
        """Standardizes inputs by the mean and std of the rows of ``x``.

        A column that is constant in ``x`` (say the absorbing flag before any episode ended)
        passes through unchanged rather than being blown up by a tiny std.
        """
        rows = x.reshape(-1, self.input_dim)
        if len(rows) == 0:
            return
        mean, std = rows.mean(axis=0), rows.std(axis=0)
        const = std < 1e-6
        mean[const], std[const] = 0.0, 1.0
        self.input_mean.copy_(torch.as_tensor(mean))
        self.input_std.copy_(torch.as_tensor(np.maximum(std, 1e-3)))

    def members(self, x: torch.Tensor) -> torch.Tensor:
        """Per-member rewards: ``[B, D] -> [E, B]`` (or ``[E, B, D] -> [E, B]``)."""
        h = (x - self.input_mean) / self.input_std
        if h.dim() == 2:
            h = h.unsqueeze(0).expand(self.ensemble_size, -1, -1)
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            h = torch.relu(h) if i < n - 1 else torch.tanh(h)
        return h.squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Ensemble reward ``[B, D] -> [B]`` in [-1, 1]."""
        return self.members(x).mean(dim=0)

    @torch.inference_mode()
    def predict(self, x: np.ndarray, chunk: int = 1024, bfloat16: bool = False) -> np.ndarray:
        """Numpy in, numpy out, no autograd: for relabelling rollouts.

        Runs in chunks of ``chunk`` rows, which keeps activations in cache: measured 1.8x faster
        than one 16k-row batch on one core. ``bfloat16`` (opt-in) runs the matmuls under CPU
        autocast in bfloat16: measured 3.5x faster for 3 x 256-256-256 on a CPU with AMX, with
        rewards off by up to 1e-3; on CPUs without bfloat16 units it can be slower.
        """
        xt = torch.as_tensor(x, dtype=torch.float32)
        if not bfloat16:
            return self._predict_into_buffers(xt, chunk)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out = torch.cat([self.forward(xt[i : i + chunk]) for i in range(0, len(xt), chunk)])
        return out.float().numpy()

    def _predict_into_buffers(self, xt: torch.Tensor, chunk: int) -> np.ndarray:
        """:meth:`forward`'s operations, bit for bit, into activation buffers allocated once per
        call instead of once per chunk and layer: 20-25% faster for 16k rows of 3 x 256-256-256
        on one core here, and no allocator churn that slows PPO's own updates after it
        (benchmarks/throughput.py, ``relabel``)."""
        n_rows, n_layers = len(xt), len(self.weights)
        out = torch.empty(n_rows)
        width = min(chunk, n_rows)
        normed = torch.empty(width, self.input_dim)
        e = self.ensemble_size
        acts = [torch.empty(e * width * w.shape[2]) for w in self.weights]
        for i in range(0, n_rows, chunk):
            rows = xt[i : i + chunk]
            m = len(rows)
            h = torch.sub(rows, self.input_mean, out=normed[:m]).div_(self.input_std)
            h = h.unsqueeze(0).expand(e, -1, -1)
            for j, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
                # a contiguous [E, m, out] view (a short last chunk too: a strided out= slice
                # takes another BLAS path, and other bits)
                a = acts[j][: e * m * w.shape[2]].view(e, m, w.shape[2])
                torch.baddbmm(b, h, w, out=a)
                h = a.relu_() if j < n_layers - 1 else a.tanh_()
            torch.mean(h.squeeze(-1), dim=0, out=out[i : i + m])
        return out.numpy()

    # --- files -----------------------------------------------------------------------------

    def save(self, path: Path, meta: dict[str, Any] | None = None) -> None:
        """Saves a plain dict of tensors and metadata (loadable with ``weights_only=True``).

        Raises:
            DataError: a weight is NaN or infinite (nothing is written).
        """
        _check_finite(self.state_dict(), path)
        blob = {
            "format": "prefpipe.reward_ensemble/1",
            "input_dim": self.input_dim,
            "hidden": list(self.hidden),
            "ensemble_size": self.ensemble_size,
            "meta": dict(meta or {}),
            "state_dict": self.state_dict(),
        }
        if self.ending_steps:  # absent means per step: files of per-step models keep their bytes
            blob["ending_steps"] = self.ending_steps
        # Saved through memory: torch names the archive's root folder after the file and the
        # temporary name is random, so saving to disk directly would never give the same bytes.
        buf = io.BytesIO()
        torch.save(blob, buf)
        with atomic_path(path) as tmp:
            tmp.write_bytes(buf.getvalue())

    @classmethod
    def load(cls, path: Path, input_dim: int | None = None) -> RewardEnsemble:
        """Loads a model saved by :meth:`save`.

        Raises:
            DataError: the file is missing, corrupt, of another format, or for another input size.
        """
        try:
            blob = torch.load(path, map_location="cpu", weights_only=True)
        except FileNotFoundError:
            raise DataError(f"{path}: reward model file not found") from None
        except Exception as err:  # torch raises several types for a damaged file
            raise DataError(f"{path}: not a readable reward model ({type(err).__name__})") from None
        if not isinstance(blob, dict) or blob.get("format") != "prefpipe.reward_ensemble/1":
            raise DataError(f"{path}: not a prefpipe reward model (field 'format')")
        if input_dim is not None and blob["input_dim"] != input_dim:
            raise DataError(
                f"{path}: field 'input_dim' is {blob['input_dim']}, the task's "
                f"observation + action size is {input_dim}"
            )
        ending = blob.get("ending_steps", 0)  # files written before the field: per step
        if not isinstance(ending, int) or isinstance(ending, bool) or ending < 0:
            raise DataError(f"{path}: field 'ending_steps' is {ending!r}: not an integer >= 0")
        model = cls(
            int(blob["input_dim"]),
            tuple(blob["hidden"]),
            int(blob["ensemble_size"]),
            ending_steps=ending,
        )
        if not isinstance(blob.get("state_dict"), dict):
            raise DataError(f"{path}: reward model field 'state_dict' is missing or not a mapping")
        _check_finite(blob["state_dict"], path)
        try:
            model.load_state_dict(blob["state_dict"])
        except (RuntimeError, KeyError) as err:
            raise DataError(f"{path}: field 'state_dict' does not fit the model ({err})") from None
        _check_finite(model.state_dict(), path)
        model.eval()
        return model


def _check_finite(state: dict[str, torch.Tensor], path: Path) -> None:
    """Every tensor float32 and finite (a cast or a NaN would load silently otherwise)."""
    for name, t in state.items():
        if not isinstance(t, torch.Tensor) or t.dtype != torch.float32:
            kind = t.dtype if isinstance(t, torch.Tensor) else type(t).__name__
            raise DataError(
                f"{path}: reward model field 'state_dict.{name}' is {kind}: not float32"
            )
        if not bool(torch.isfinite(t).all()):
            raise DataError(f"{path}: reward model field 'state_dict.{name}' holds NaN or inf")


# --- Bradley-Terry ------------------------------------------------------------------------


def preference_logits(returns_a: torch.Tensor, returns_b: torch.Tensor) -> torch.Tensor:
    """log p(a > b) - log p(b > a) = R(a) - R(b): the logit of eq. 3."""
    return returns_a - returns_b


def bradley_terry_loss(
    returns_a: torch.Tensor,
    returns_b: torch.Tensor,
    labels: torch.Tensor,
    weights: torch.Tensor | None = None,
    noise_prob: float = 0.0,
) -> torch.Tensor:
    """Eq. 4: ``-sum zeta_1 log p(a > b) + zeta_2 log p(b > a)``, averaged over labelled queries.

    Args:
        returns_a, returns_b: summed predicted rewards of each segment, ``[..., Q]``.
        labels: ``[Q, 2]`` zeta; (0, 0) contributes no gradient, (0.5, 0.5) pulls the returns
            together.
        weights: optional ``[..., Q]`` per-query weights (bootstrap resampling of the ensemble).
        noise_prob: chance that an answer is uniformly random (Christiano et al. 2017 use 0.1):
            p = (1 - noise_prob) * p_BT + noise_prob / 2. With a 0%-error oracle this keeps the
            fit from driving the tanh outputs into saturation, where "landed" and "alive on the
            ground" both sit at +1 and can no longer be ordered.
    """
    logit = preference_logits(returns_a, returns_b)
    if noise_prob:
        p_ab = (1 - noise_prob) * torch.sigmoid(logit) + noise_prob / 2
        log_ab, log_ba = torch.log(p_ab), torch.log1p(-p_ab)
    else:
        log_ab, log_ba = F.logsigmoid(logit), F.logsigmoid(-logit)
    per_query = -(labels[:, 0] * log_ab + labels[:, 1] * log_ba)
    if weights is not None:
        per_query = per_query * weights
    n = labels.sum(dim=1).gt(0).sum().clamp(min=1)
    return per_query.sum(dim=-1).sum() / n


@dataclass(frozen=True)
class FitResult:
    """What one fit of a reward model reports."""

    train_loss: float
    train_accuracy: float
    val_accuracy: float
    """Share of held-out strict preferences whose sign the model gets right (nan if none)."""
    n_train: int
    n_val: int


def step_weights(mask: np.ndarray, ending_steps: int) -> np.ndarray:
    """How many times each row of ``[Q, k]`` segments counts in a segment's return.

    ``ending_steps`` 0: every row once, absorbing ones included (the absorbing state pays per
    step). ``n`` > 0: real steps once; the first absorbing row after a real step (the terminal
    transition inside the window) ``n`` times; every other absorbing row 0, so a window that
    starts after the ending (a tail window) earns nothing there, as the env pays nothing after
    an ending. This is the env's own shape on LunarLander (a one-off +-100 at the end), which a
    [-1, 1] reward per step cannot hold. A window whose last row is the terminal step has no
    absorbing row to score the ending from: its ending is not counted (one window in ``k``).
    """
    mask = np.asarray(mask, dtype=np.float32)
    if not ending_steps:
        return np.ones_like(mask)
    absorbing = mask < 0.5
    after_real = np.zeros_like(absorbing)
    after_real[:, 1:] = absorbing[:, 1:] & ~absorbing[:, :-1]
    return (mask + ending_steps * after_real).astype(np.float32)


def segment_returns(model: RewardEnsemble, seg: Segments, members: bool = False) -> torch.Tensor:
    """Each segment's return, its rows weighted by :func:`step_weights`: ``[Q]`` (``[E, Q]``
    with ``members=True``)."""
    q, k, d = seg.obs_act.shape
    x = torch.as_tensor(seg.obs_act.reshape(q * k, d))
    r = model.members(x) if members else model(x)
    w = torch.as_tensor(step_weights(seg.mask, model.ending_steps))
    return (r.reshape(*r.shape[:-1], q, k) * w).sum(dim=-1)


def distinct_step_returns(model: RewardEnsemble, seg: Segments) -> np.ndarray:
    """:func:`segment_returns` (ensemble mean, no autograd) for segments that share steps, as
    segment pairs cut from a few episodes do: each distinct step row is scored once, then the
    windows are summed. The audit's 1,000 Hopper pairs of 100 steps (two calls of 100k rows) had
    3,277 and 3,380 distinct rows at seed 0. Equal to :func:`segment_returns` up to float32
    rounding."""
    q, k, d = seg.obs_act.shape
    rows, inverse = np.unique(seg.obs_act.reshape(q * k, d), axis=0, return_inverse=True)
    r = model.predict(rows)[inverse.reshape(-1)].reshape(q, k)
    return (r * step_weights(seg.mask, model.ending_steps)).sum(axis=1)


def preference_accuracy(
    model: RewardEnsemble, seg_a: Segments, seg_b: Segments, labels: np.ndarray
) -> float:
    """Share of strict labels ((1,0) or (0,1)) whose order the model predicts."""
    strict = np.abs(labels[:, 0] - labels[:, 1]) == 1
    if not strict.any():
        return float("nan")
    with torch.no_grad():
        diff = (segment_returns(model, seg_a) - segment_returns(model, seg_b)).numpy()
    return float(np.mean((diff[strict] > 0) == (labels[strict, 0] > labels[strict, 1])))


def _take(seg: Segments, idx: np.ndarray) -> Segments:
    return Segments(seg.obs_act[idx], seg.mask[idx], seg.env_reward[idx], seg.features[idx])


def fit_reward_model(
    model: RewardEnsemble,
    seg_a: Segments,
    seg_b: Segments,
    labels: np.ndarray,
    config: RewardModelConfig,
    rng: np.random.Generator,
    epochs: int,
    normalize: bool = True,
) -> FitResult:
    """Fits ``model`` in place on labelled pairs by minimizing eq. 4.

    A share ``config.val_fraction`` of the queries is held out for accuracy. Each member sees its
    own bootstrap resample of the training queries (as weights), so the ensemble's spread means
    something.
    """
    q = len(labels)
    perm = rng.permutation(q)
    n_val = round(config.val_fraction * q) if q >= 5 else 0
    val_idx, train_idx = perm[:n_val], perm[n_val:]
    ta, tb, tl = _take(seg_a, train_idx), _take(seg_b, train_idx), labels[train_idx]
    if normalize:
        model.set_normalization(np.concatenate([ta.obs_act, tb.obs_act]))
    boot = rng.multinomial(
        len(train_idx),
        np.full(len(train_idx), 1 / max(len(train_idx), 1)),
        size=model.ensemble_size,
    ).astype(np.float32)
    opt = torch.optim.AdamW(
        model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    xa = torch.as_tensor(ta.obs_act)
    xb = torch.as_tensor(tb.obs_act)
    wa = torch.as_tensor(step_weights(ta.mask, model.ending_steps))
    wb = torch.as_tensor(step_weights(tb.mask, model.ending_steps))
    lab = torch.as_tensor(tl, dtype=torch.float32)
    w_all = torch.as_tensor(boot)
    model.train()
    last = float("nan")
    n_train = len(train_idx)
    bs = config.batch_size
    for _ in range(epochs):
        order = torch.as_tensor(rng.permutation(n_train))
        total, count = 0.0, 0
        for s in range(0, n_train, bs):
            b = order[s : s + bs]
            k = xa.shape[1]
            x = torch.cat([xa[b], xb[b]]).reshape(-1, xa.shape[-1])
            r = model.members(x).reshape(model.ensemble_size, 2, len(b), k)
            ra, rb = (r[:, 0] * wa[b]).sum(-1), (r[:, 1] * wb[b]).sum(-1)
            loss = bradley_terry_loss(ra, rb, lab[b], w_all[:, b], config.noise_prob)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
            count += len(b)
        last = total / max(count, 1)
    model.eval()
    train_acc = preference_accuracy(model, ta, tb, tl) if n_train else float("nan")
    val_acc = (
        preference_accuracy(model, _take(seg_a, val_idx), _take(seg_b, val_idx), labels[val_idx])
        if n_val
        else float("nan")
    )
    return FitResult(last, train_acc, val_acc, n_train, n_val)
