"""Small statistics for Monte Carlo reports: intervals and tests (stdlib + numpy, no scipy).

* :func:`wilson` -- the Wilson score interval of a binomial rate k / n:
  ``(p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = k/n``; unlike the
  normal (Wald) interval it stays inside [0, 1] and is not empty at k = 0 (upper bound
  ``z^2 / (n + z^2)``, 0.0038 for n = 1000 at 95 %).
* :func:`mean_interval` -- the normal-approximation interval of a mean, ``m +- z s / sqrt(n)``
  (n >= 30 in the reports' defaults, where the t and normal quantiles differ by < 4 %), clipped to
  the data's range (a mean cannot leave it, e.g. a count's interval does not go below 0).
* :func:`binom_sf` -- the exact upper tail P(X >= k) of Binomial(n, p), summed in log space
  (``lgamma``), for the one-sided test of a measured rate against a promised bound.
* :func:`chi2_quantile` -- the Wilson-Hilferty approximation of a chi-square quantile,
  ``k (1 - 2/(9k) + z sqrt(2/(9k)))^3`` (relative error < 1e-3 for k >= 30; the NEES bands use
  k = 3 N with N the number of runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Z95", "Interval", "wilson", "mean_interval", "binom_sf", "chi2_quantile", "normal_quantile"]

#: The two-sided 95 % standard normal quantile.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Interval:
    """A point estimate with its 95 % interval ``[lo, hi]``."""

    value: float
    lo: float
    hi: float

    def to_json(self) -> dict[str, float]:
        return {"value": self.value, "lo": self.lo, "hi": self.hi}

    def __str__(self) -> str:
        return f"{self.value:.4g} [{self.lo:.4g}, {self.hi:.4g}]"


def wilson(k: int, n: int, z: float = Z95) -> Interval:
    """The rate k / n with its Wilson score interval (n >= 1)."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"wilson: need 0 <= k <= n, n >= 1, got k={k}, n={n}")
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return Interval(p, 0.0 if k == 0 else max(0.0, centre - half), 1.0 if k == n else min(1.0, centre + half))


def mean_interval(x: Sequence[float] | np.ndarray, z: float = Z95) -> Interval:
    """The mean of x with its normal-approximation interval (NaNs dropped; NaN for no data)."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if len(a) == 0:
        return Interval(math.nan, math.nan, math.nan)
    m = float(a.mean())
    half = z * float(a.std(ddof=1)) / math.sqrt(len(a)) if len(a) > 1 else 0.0
    return Interval(m, max(m - half, float(a.min())), min(m + half, float(a.max())))


def binom_sf(k: int, n: int, p: float) -> float:
    """P(X >= k) for X ~ Binomial(n, p), exact (log-space sum of the pmf)."""
    if k <= 0:
        return 1.0
    if k > n:
        return 0.0
    if p <= 0.0:
        return 0.0
    if p >= 1.0:
        return 1.0
    lp, lq = math.log(p), math.log1p(-p)
    logs = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * lp + (n - i) * lq
            for i in range(k, n + 1)]
    top = max(logs)
    return min(1.0, math.exp(top) * math.fsum(math.exp(v - top) for v in logs))


def normal_quantile(q: float) -> float:
    """The standard normal quantile (inverse CDF) by bisection on ``math.erf`` (to 1e-12)."""
    if not 0.0 < q < 1.0:
        raise ValueError(f"normal_quantile: q must be in (0, 1), got {q}")
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < q:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


def chi2_quantile(k: int, q: float) -> float:
    """The q-quantile of chi-square with k degrees of freedom (Wilson-Hilferty)."""
    h = 2.0 / (9.0 * k)
    return k * (1.0 - h + normal_quantile(q) * math.sqrt(h)) ** 3
