"""The statistics of the report: Student-t intervals, Welch's difference of means, Spearman's rho.

All three come from ``scipy.stats``; these wrappers only fix the conventions
of the report: non-finite values are dropped, an interval is a half-width
(NaN when a side has fewer than two values), and degenerate inputs give NaN
rather than a warning.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Iterable, Sequence

import numpy as np
from scipy import stats as scipy_stats  # type: ignore[import-untyped]  # untyped; scipy-stubs not pinned

__all__ = ["MIN_TRIALS", "mean_ci", "not_enough", "spearman", "t_quantile", "welch"]

# The fewest trials per condition a report's rule is judged on. Below it the
# 95 % t interval of a mean is at least t(0.975, 3) = 3.18 standard errors
# wide, and a rank correlation over so few trials swings with one of them:
# the verdict would say more about the trial count than about the model.
MIN_TRIALS = 5


def not_enough(n: int, needed: int = MIN_TRIALS) -> str | None:
    """The verdict when a rule has too few trials: ``not enough trials (n = 2; this rule needs ≥ 5)``."""
    return f"not enough trials (n = {n}; this rule needs ≥ {needed})" if n < needed else None


@functools.lru_cache(maxsize=256)
def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` (> 0, may be fractional) degrees of freedom."""
    # Cached: the per-iteration tables ask for the same few (p, df) thousands of times.
    return float(scipy_stats.t.ppf(p, df))


def _finite(values: Iterable[float | None]) -> np.ndarray:
    return np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)


def mean_ci(values: Iterable[float | None], level: float = 0.95) -> tuple[float, float, int]:
    """(mean, CI half-width, n) of the finite values; half-width is NaN when n < 2."""
    x = _finite(values)
    n = len(x)
    if n == 0:
        return math.nan, math.nan, 0
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan, n
    sd = float(x.std(ddof=1))
    return mean, t_quantile(0.5 + level / 2, n - 1) * sd / math.sqrt(n), n


def welch(a: Sequence[float], b: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """(mean(a) - mean(b), CI half-width) by Welch's t; half-width NaN if a side has n < 2."""
    x, y = _finite(a), _finite(b)
    if len(x) == 0 or len(y) == 0:
        return math.nan, math.nan
    diff = float(x.mean() - y.mean())
    if len(x) < 2 or len(y) < 2:
        return diff, math.nan
    if x.var(ddof=1) == 0.0 and y.var(ddof=1) == 0.0:
        return diff, 0.0  # no spread on either side: scipy's t is undefined, the difference is exact
    with warnings.catch_warnings():
        # One constant side is a valid Welch input; scipy warns of "precision loss" on it all the same.
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = scipy_stats.ttest_ind(x, y, equal_var=False).confidence_interval(level)
    return diff, float(high - low) / 2


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties); NaN with fewer than 3 pairs or a constant side."""
    if len(x) < 3:
        return math.nan
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if np.ptp(xs) == 0 or np.ptp(ys) == 0:
        return math.nan  # undefined (scipy would warn and return NaN too)
    return float(scipy_stats.spearmanr(xs, ys).statistic)
