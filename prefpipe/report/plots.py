"""The report's figures, as inline SVG: learning curves and the two Pareto views.

Steps read as 200k / 1.2M, axis labels carry units, symbols are matplotlib mathtext, and at most
five ticks per axis keep the labels apart. A figure whose inputs have not run is None; the
template says so in its place.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib
import numpy as np
import pandas as pd

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.ticker import FuncFormatter, MaxNLocator

from prefpipe.report.queries import curve_by_queries, rolling_mean

R_BETA = r"$R_\beta$"
RHAT_BETA = r"$\hat{R}_\beta$"
RHAT_H = r"$\hat{R}_H$"


def human_number(v: float, _pos: object = None) -> str:
    """Tick text: 1500 -> 1.5k, 200000 -> 200k, 1.2e6 -> 1.2M; small numbers as %g."""
    a = abs(v)
    for div, suffix in ((1e6, "M"), (1e3, "k")):
        if a >= div:
            return f"{v / div:.3g}{suffix}"
    return f"{v:.3g}"


def _axes(figsize: tuple[float, float] = (5.2, 3.3)) -> tuple[Any, Any]:
    fig, ax = plt.subplots(figsize=figsize)
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=5))
        axis.set_major_formatter(FuncFormatter(human_number))
    ax.tick_params(labelsize=8)
    ax.grid(alpha=0.3)
    return fig, ax


def _svg(fig: Any) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg") :]


def _smooth(y: np.ndarray, n: int = 20) -> np.ndarray:
    return y if len(y) < 2 else rolling_mean(y, n)


def mean_curve(curves: Sequence[pd.DataFrame], column: str) -> tuple[np.ndarray, np.ndarray]:
    """Seeds' smoothed curves on a common step grid, averaged (where they all reach)."""
    usable = [c for c in curves if column in c and len(c) >= 1]
    if not usable:
        return np.array([]), np.array([])
    lo = max(float(c["step"].min()) for c in usable)
    hi = min(float(c["step"].max()) for c in usable)
    if len(usable) == 1 or hi <= lo:
        c = usable[0].sort_values("step")
        return c["step"].to_numpy(float), _smooth(c[column].to_numpy(float))
    grid = np.linspace(lo, hi, 100)
    ys = []
    for c in usable:
        c = c.sort_values("step")
        ys.append(np.interp(grid, c["step"].to_numpy(float), _smooth(c[column].to_numpy(float))))
    return grid, np.mean(ys, axis=0)


def curve_plot(
    curves: Mapping[str, Sequence[pd.DataFrame]], column: str, ylabel: str, title: str
) -> str | None:
    """One line per entry (mean over its seeds); None when no curve has ``column``."""
    fig, ax = _axes()
    drawn = 0
    cmap = plt.get_cmap("viridis")
    for i, (name, cs) in enumerate(curves.items()):
        x, y = mean_curve(cs, column)
        if len(x):
            color = cmap(i / max(1, len(curves) - 1)) if len(curves) > 1 else "C0"
            ax.plot(x, y, label=name, lw=1.4, color=color)
            drawn += 1
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    if len(curves) > 1:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    return _svg(fig)


def pareto_plot(
    points: Sequence[Mapping[str, Any]],
    base: Sequence[Mapping[str, Any]],
    x: str,
    y: str,
    xlabel: str,
    ylabel: str,
    title: str,
) -> str | None:
    """Every policy's (x, y), coloured and labelled by Omega_H; pi_beta as black squares."""
    pts = [p for p in points if p.get(x) is not None and p.get(y) is not None]
    bs = [p for p in base if p.get(x) is not None and p.get(y) is not None]
    if not pts and not bs:
        return None
    fig, ax = _axes((4.8, 3.5))
    if pts:
        sc = ax.scatter(
            [p[x] for p in pts],
            [p[y] for p in pts],
            c=[p["omega_human"] for p in pts],
            cmap="viridis",
            vmin=0,
            vmax=1,
            s=40,
            edgecolors="k",
        )
        cb = fig.colorbar(sc, ax=ax, pad=0.02)
        cb.set_label(r"$\Omega_H$", fontsize=9)
        cb.ax.tick_params(labelsize=7)
    if bs:
        ax.scatter([p[x] for p in bs], [p[y] for p in bs], marker="s", c="k", s=36)
        ax.scatter([], [], marker="s", c="k", s=36, label=r"$\pi_\beta$")
        ax.legend(fontsize=7, loc="best")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    return _svg(fig)


def task_plots(
    task_name: str,
    metric_label: str,
    baseline_curves: Sequence[pd.DataFrame | None],
    sweep_curves: Mapping[float, Sequence[pd.DataFrame | None]],
    points: Sequence[Mapping[str, Any]],
    base_points: Sequence[Mapping[str, Any]],
) -> dict[str, str | None]:
    """The five figures of one task (None for a figure with nothing to draw)."""
    base = {r"$\pi_\beta$": [c for c in baseline_curves if c is not None]}
    sweeps = {
        rf"$\Omega_H = {h:g}$": [c for c in cs if c is not None] for h, cs in sweep_curves.items()
    }
    ret = f"episode return of {R_BETA} (env reward)"
    return {
        "baseline": curve_plot(base, "env_return", ret, f"{task_name}: training " + r"$\pi_\beta$"),
        "sweep_return": curve_plot(sweeps, "env_return", ret, f"{task_name}: Ω policies"),
        "sweep_metric": curve_plot(sweeps, "metric", metric_label, f"{task_name}: Ω policies"),
        "pareto_learned": pareto_plot(
            points,
            base_points,
            "learned_baseline_return_mean",
            "learned_human_return_mean",
            f"return of {RHAT_BETA} (learned, per episode)",
            f"return of {RHAT_H} (learned, per episode)",
            "Pareto view, learned objectives",
        ),
        "pareto_true": pareto_plot(
            points,
            base_points,
            "env_return_mean",
            "metric",
            ret,
            metric_label,
            "Pareto view, true return vs metric",
        ),
    }


def queries_plot(
    variants: Mapping[str, Sequence[pd.DataFrame | None]],
    column: str,
    ylabel: str,
    title: str,
    window: int,
    level: float | None = None,
) -> str | None:
    """``column`` against labelled queries used, one line per variant (mean over seeds) in its
    95% band; a dashed line at ``level``. None when no variant has a curve."""
    fig, ax = _axes()
    drawn = 0
    for i, (name, cs) in enumerate(variants.items()):
        got = curve_by_queries(cs, column, window)
        if got is None:
            continue
        grid, mean, low, high = got
        ax.plot(grid, mean, lw=1.4, color=f"C{i}", label=name)
        ax.fill_between(grid, low, high, color=f"C{i}", alpha=0.2, lw=0)
        drawn += 1
    if not drawn:
        plt.close(fig)
        return None
    if level is not None:
        ax.axhline(level, color="k", ls="--", lw=0.8, label="L (mean over seeds)")
    ax.set_xlabel("labelled queries used")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    return _svg(fig)


def _whiskers(iv: Mapping[str, Any], scale: float = 1.0) -> tuple[float, list[float]]:
    """Mean and the [below, above] lengths of its interval's whiskers (0 with one seed)."""
    m = iv["mean"] * scale
    if iv["low"] is None or iv["high"] is None:
        return m, [0.0, 0.0]
    return m, [m - iv["low"] * scale, iv["high"] * scale - m]


def front_plot(
    points: Sequence[Mapping[str, Any]], xlabel: str, ylabel: str, title: str, x_scale: float = 1.0
) -> str | None:
    """Each policy at its mean over seeds with 95% whiskers on both axes: the non-dominated ones
    joined and filled, the dominated ones faded; pi_beta a black square. None: nothing ran."""
    pts = [p for p in points if p["x"] is not None and p["y"] is not None]
    if not pts:
        return None
    fig, ax = _axes((5.6, 3.9))
    cmap = plt.get_cmap("viridis")
    for p in pts:
        x, xerr = _whiskers(p["x"], x_scale)
        y, yerr = _whiskers(p["y"])
        h = p["omega_human"]
        color = "k" if h is None else cmap(h)
        alpha = 1.0 if p["nondominated"] else 0.3
        ax.errorbar(
            [x],
            [y],
            xerr=[[xerr[0]], [xerr[1]]],
            yerr=[[yerr[0]], [yerr[1]]],
            fmt="s" if h is None else "o",
            ms=7,
            color=color,
            mfc=color if p["nondominated"] else "white",
            mec=color,
            ecolor=color,
            elinewidth=1.0,
            capsize=2.5,
            alpha=alpha,
            zorder=3,
        )
        text = r"$\pi_\beta$" if h is None else f"{h:g}"
        ax.annotate(
            text, (x, y), xytext=(5, 4), textcoords="offset points", fontsize=8, alpha=alpha
        )
    front = sorted((p["x"]["mean"] * x_scale, p["y"]["mean"]) for p in pts if p["nondominated"])
    if len(front) > 1:
        ax.plot(*zip(*front, strict=True), color="C3", lw=1.2, zorder=2)
    ax.plot([], [], color="C3", lw=1.2, marker="o", mfc="C3", mec="C3", label="non-dominated")
    ax.plot([], [], ls="", marker="o", mfc="white", mec="grey", alpha=0.5, label="dominated")
    ax.plot([], [], ls="", marker="s", color="k", label=r"$\pi_\beta$")
    ax.legend(fontsize=7, loc="best")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title + r" (labels: $\Omega_H$; whiskers: 95% interval over seeds)", fontsize=9)
    return _svg(fig)
