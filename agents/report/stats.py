"""Paired statistics over scenarios (scipy): Wilcoxon signed-rank, exact McNemar, bootstrap CIs."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats  # type: ignore[import-untyped]


def wilcoxon_p(x: ArrayLike, y: ArrayLike) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired samples (1.0 when all pairs tie)."""
    d = np.asarray(x, dtype=float) - np.asarray(y, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0 or np.all(d == 0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def mcnemar_exact_p(a: ArrayLike, b: ArrayLike) -> tuple[float, int, int]:
    """Exact McNemar test of paired binary outcomes.

    Returns:
        (two-sided p, n01 = pairs with a false and b true, n10 = a true and b false).
    """
    x = np.asarray(a, dtype=bool)
    y = np.asarray(b, dtype=bool)
    n10 = int(np.sum(x & ~y))
    n01 = int(np.sum(~x & y))
    n = n01 + n10
    if n == 0:
        return 1.0, n01, n10
    return float(stats.binomtest(min(n01, n10), n, 0.5).pvalue), n01, n10


def bootstrap_ci(
    diff: ArrayLike, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of a sample.

    The report uses it on paired differences (condition minus baseline, per scenario) and on
    per-episode values (the figures' error bars). Fewer than two values, or all equal: (m, m).
    """
    d = np.asarray(diff, dtype=float)
    d = d[np.isfinite(d)]
    if d.size < 2 or np.all(d == d[0]):
        m = float(d.mean()) if d.size else math.nan
        return m, m
    res = stats.bootstrap(
        (d,),
        np.mean,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method="percentile",
        random_state=seed,
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def relative_change(new: float, old: float) -> float:
    """(new - old) / |old| in percent (nan when old is 0)."""
    if old == 0 or not math.isfinite(old) or not math.isfinite(new):
        return math.nan
    return 100.0 * (new - old) / abs(old)


def format_p(p: float | None) -> str:
    """A p-value for a table: ``<0.001``, three decimals, or ``n/a`` (None or NaN)."""
    if p is None or math.isnan(p):
        return "n/a"
    return "<0.001" if p < 0.001 else f"{p:.3f}"
