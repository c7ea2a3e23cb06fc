"""PNG figures of a grid: evaluation return vs environment step (IQM over seeds with a 95 % bootstrap band),
and the Relative Score of every agent as bars (the paper's Fig. "dmcbox" as a ranking)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on clusters and CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sslrl.experiments.results import GridResults  # noqa: E402
from sslrl.experiments.stats import bootstrap_ci, iqm  # noqa: E402
from sslrl.experiments.tables import env_label  # noqa: E402


def plot_curves(results: GridResults, path: str | Path, n_resamples: int = 1000) -> Path:
    """One panel per env; one line per agent: IQM over seeds at each evaluation step, band = 95 % CI."""
    return _save(curves_figure(results, n_resamples), path)


def curves_figure(results: GridResults, n_resamples: int = 1000) -> plt.Figure:
    n = len(results.envs)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    colours = {agent: f"C{i % 10}" for i, agent in enumerate(results.agents)}  # one colour per agent everywhere
    for ax, env in zip(axes.flat, results.envs, strict=False):
        seeds = {}
        for agent in results.agents:
            steps, returns = results.curves(agent, env)
            if steps.size == 0:
                continue
            seeds[agent] = returns.shape[0]
            centre = iqm(returns, axis=0)
            band = np.array([bootstrap_ci(returns[:, j], n_resamples=n_resamples) for j in range(steps.size)])
            ax.plot(steps, centre, label=agent, color=colours[agent])
            ax.fill_between(steps, band[:, 0], band[:, 1], color=colours[agent], alpha=0.2, linewidth=0)
        # the legend is shared by every panel, so each panel says its own seed counts
        counts = set(seeds.values())
        said = (f"n={next(iter(counts))} seed{'s' if counts != {1} else ''}" if len(counts) == 1
                else ", ".join(f"{a} n={k}" for a, k in seeds.items()))
        ax.set_title(f"{env_label(env)} ({said})" if seeds else env_label(env), fontsize=9)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("return (IQM)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    by_label = {}
    for ax in axes.flat:  # every agent once, even one that has no curve in the first panel
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            by_label.setdefault(label, handle)
    handles, labels = list(by_label.values()), list(by_label)
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), frameon=False)
    fig.tight_layout(rect=(0, 0.08 if handles else 0, 1, 1))
    return fig


def plot_relative_scores(relative: dict[str, float], path: str | Path) -> Path:
    """Horizontal bars, best agent on top; green above the agents' average (0), red below."""
    return _save(relative_scores_figure(relative), path)


def relative_scores_figure(relative: dict[str, float]) -> plt.Figure:
    items = sorted(((a, s) for a, s in relative.items() if math.isfinite(s)), key=lambda kv: kv[1])
    fig, ax = plt.subplots(figsize=(6, 0.4 * max(len(items), 2) + 1))
    if items:
        names, values = zip(*items, strict=True)
        values = tuple(0.0 if abs(v) < 1e-9 else v for v in values)  # rounding noise of a sum that is 0
        ax.barh(names, values, color=["tab:green" if v >= 0 else "tab:red" for v in values])
        for y, v in enumerate(values):
            ax.text(v, y, f" {v:.2f} ", va="center", ha="left" if v >= 0 else "right", fontsize=8)
        if max(abs(v) for v in values) == 0:  # every agent scores the same: a readable axis, not a 1e-16 one
            ax.set_xlim(-1, 1)
            ax.set_title("all agents score the same", fontsize=9)
    else:
        ax.text(0.5, 0.5, "Relative Score needs at least two agents", ha="center", va="center",
                transform=ax.transAxes)
        ax.margins(x=0.15)  # room for the value labels beside the longest bars
    ax.axvline(0, color="black", linewidth=0.8)
    ax.set_xlabel("Relative Score")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return fig


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
