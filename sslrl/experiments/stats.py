"""The paper's statistics: IQM and standard deviation over seeds, bootstrap intervals, the Relative Score.

- IQM: the mean of the middle 50 % (``scipy.stats.trim_mean(x, 0.25)``, as rliable computes it). With
  fewer than 4 values nothing is trimmed and the IQM is the plain mean.
- Standard deviations are sample standard deviations (ddof = 1). The paper does not say which; ddof = 1
  reproduces the Relative Scores printed in tab:DMC to within 0.001 from the table's own IQMs, while
  ddof = 0 is off by up to 0.22 (checked in tests/experiments/test_stats.py), so the authors' tables used
  pandas' default. The seed spread in "IQM ± std" uses the same convention.
- Relative Score of agent A: sum over envs of (IQM[A, e] - mean_A'(IQM[A', e])) / std_A'(IQM[A', e]).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats as sps

DDOF = 1


def iqm(values: Sequence[float] | np.ndarray, axis: int | None = None) -> float | np.ndarray:
    """Interquartile mean: the mean after cutting 25 % from each end."""
    return sps.trim_mean(np.asarray(values, dtype=float), 0.25, axis=axis)


def seed_std(values: Sequence[float] | np.ndarray) -> float:
    """Sample standard deviation; NaN for a single value (one seed has no spread)."""
    x = np.asarray(values, dtype=float)
    return float(np.std(x, ddof=DDOF)) if x.size > DDOF else float("nan")


def bootstrap_ci(values: Sequence[float] | np.ndarray, confidence: float = 0.95, n_resamples: int = 2000,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the IQM over seeds (scipy.stats.bootstrap).

    Percentile, not BCa: BCa is undefined for the degenerate samples small grids produce (all seeds equal).
    One value, or identical values, give the point itself.
    """
    x = np.asarray(values, dtype=float)
    if x.size < 2 or np.all(x == x[0]):
        point = float(iqm(x)) if x.size else float("nan")
        return point, point
    res = sps.bootstrap((x,), lambda s, axis: iqm(s, axis=axis), confidence_level=confidence,
                        n_resamples=n_resamples, method="percentile", vectorized=True,
                        rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def relative_scores(iqms: Mapping[str, Mapping[str, float]], envs: Sequence[str] | None = None) -> dict[str, float]:
    """The paper's Relative Score of every agent from ``iqms[agent][env]``.

    Only envs where every agent has a score count (a partial grid still ranks its finished cells). An env
    where all agents tie (std 0) adds nothing. Fewer than two agents: every score is NaN.
    """
    agents = list(iqms)
    if envs is None:
        envs = list(dict.fromkeys(e for a in agents for e in iqms[a]))
    common = [e for e in envs if all(e in iqms[a] and np.isfinite(iqms[a][e]) for a in agents)]
    if len(agents) < 2:
        return {a: float("nan") for a in agents}
    total = np.zeros(len(agents))
    for env in common:
        column = np.array([iqms[a][env] for a in agents], dtype=float)
        spread = np.std(column, ddof=DDOF)
        if spread > 0:
            total += (column - column.mean()) / spread
    return {a: float(s) for a, s in zip(agents, total, strict=True)}

