"""The statistics of usvlab's studies, in one place: rates with Wilson score intervals, paired
differences with a bootstrap interval and the Wilcoxon signed-rank test, and McNemar's exact test
on paired binary outcomes (``scipy.stats``).

Every multi-run table (``usvlab report``, ``usvlab montecarlo``'s summary, the ablation) computes
its figures here, so one study gives one set of numbers whichever command shows it.

References: E. B. Wilson (1927), "Probable inference, the law of succession, and statistical
inference", JASA 22; F. Wilcoxon (1945), "Individual comparisons by ranking methods", Biometrics
Bulletin 1; Q. McNemar (1947), "Note on the sampling error of the difference between correlated
proportions or percentages", Psychometrika 12 (the exact form: a binomial test on the discordant
pairs); B. Efron and R. Tibshirani (1993), *An Introduction to the Bootstrap* (percentile
intervals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: The confidence level of every interval usvlab reports.
CONFIDENCE = 0.95
#: Bootstrap resamples of a paired mean difference.
BOOTSTRAP_RESAMPLES = 2000


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of the proportion ``k / n`` (``nan`` for ``n = 0``)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class Rate:
    """A proportion ``k / n`` with its Wilson interval."""

    k: int
    n: int

    @property
    def value(self) -> float:
        """``k / n`` (``nan`` for ``n = 0``)."""
        return self.k / self.n if self.n else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % Wilson score interval."""
        return wilson(self.k, self.n)

    def text(self) -> str:
        """``"12.5 % [4.1, 31.0]"`` (``"-"`` without runs)."""
        if not self.n:
            return "-"
        lo, hi = self.interval
        return f"{100 * self.value:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def rate(flags: ArrayLike) -> Rate:
    """The rate of ``True`` among ``flags`` (missing values left out)."""
    v = np.asarray(flags, dtype=object)
    v = np.array([bool(x) for x in v if x is not None and not (isinstance(x, float) and math.isnan(x))], dtype=bool)
    return Rate(int(v.sum()), len(v))


@dataclass(frozen=True)
class PairedDifference:
    """The mean of paired differences ``a - b`` with a bootstrap interval and the Wilcoxon test."""

    n: int
    mean: float
    ci: tuple[float, float] | None
    p_wilcoxon: float | None


def paired_difference(differences: ArrayLike, seed: int = 0) -> PairedDifference:
    """Statistics of paired differences (``nan`` dropped).

    The interval is a percentile bootstrap of the mean (:data:`BOOTSTRAP_RESAMPLES` resamples,
    seeded, so a table is the same on every run); the p-value is the two-sided Wilcoxon
    signed-rank test.  Both need at least two differences that are not all equal (the p-value is
    1 when every difference is 0).
    """
    from scipy import stats

    d = np.asarray(differences, dtype=float)
    d = d[np.isfinite(d)]
    if len(d) == 0:
        return PairedDifference(0, math.nan, None, None)
    if len(d) < 2 or np.ptp(d) == 0:
        return PairedDifference(len(d), float(d.mean()), None, 1.0 if len(d) >= 2 and not np.any(d) else None)
    ci = stats.bootstrap(
        (d,),
        np.mean,
        confidence_level=CONFIDENCE,
        n_resamples=BOOTSTRAP_RESAMPLES,
        rng=np.random.default_rng(seed),
        method="percentile",
    ).confidence_interval
    p = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
    return PairedDifference(len(d), float(d.mean()), (float(ci.low), float(ci.high)), p)


@dataclass(frozen=True)
class McNemar:
    """McNemar's exact test on paired binary outcomes: ``only_a`` pairs where only ``a`` is true,
    ``only_b`` where only ``b`` is; ``p`` the two-sided binomial p-value on the discordant pairs."""

    n: int
    only_a: int
    only_b: int
    p: float
    difference: float


def mcnemar(a: ArrayLike, b: ArrayLike) -> McNemar:
    """McNemar's exact test of paired outcomes ``a`` and ``b`` (booleans of equal length)."""
    from scipy import stats

    x, y = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    only_a, only_b = int((x & ~y).sum()), int((~x & y).sum())
    n_disc = only_a + only_b
    p = float(stats.binomtest(only_a, n_disc, 0.5).pvalue) if n_disc else 1.0
    diff = float(x.mean() - y.mean()) if len(x) else math.nan
    return McNemar(len(x), only_a, only_b, p, diff)
