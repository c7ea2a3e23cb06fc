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
    n = len(results.envs)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, env in zip(axes.flat, results.envs, strict=False):
        for agent in results.agents:
            steps, returns = results.curves(agent, env)
            if steps.size == 0:
                continue
            centre = iqm(returns, axis=0)
            band = np.array([bootstrap_ci(returns[:, j], n_resamples=n_resamples) for j in range(steps.size)])
            (line,) = ax.plot(steps, centre, label=f"{agent} (n={returns.shape[0]})")
            ax.fill_between(steps, band[:, 0], band[:, 1], color=line.get_color(), alpha=0.2, linewidth=0)
        ax.set_title(env_label(env))
        ax.set_xlabel("environment steps")
        ax.set_ylabel("return (IQM)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), frameon=False)
    fig.tight_layout(rect=(0, 0.08 if handles else 0, 1, 1))
    return _save(fig, path)


def plot_relative_scores(relative: dict[str, float], path: str | Path) -> Path:
    """Horizontal bars, best agent on top; green above the agents' average (0), red below."""
    items = sorted(((a, s) for a, s in relative.items() if math.isfinite(s)), key=lambda kv: kv[1])
    fig, ax = plt.subplots(figsize=(6, 0.4 * max(len(items), 2) + 1))
    if items:
        names, values = zip(*items, strict=True)
        ax.barh(names, values, color=["tab:green" if v >= 0 else "tab:red" for v in values])
        for y, v in enumerate(values):
            ax.text(v, y, f" {v:.2f} ", va="center", ha="left" if v >= 0 else "right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "Relative Score needs at least two agents", ha="center", va="center",
                transform=ax.transAxes)
        ax.margins(x=0.15)  # room for the value labels beside the longest bars
    ax.axvline(0, color="black", linewidth=0.8)
    ax.set_xlabel("Relative Score")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
