"""Statistics with one spelling each: chi-square quantiles (every gate and
consistency interval: the filter's Mahalanobis gate, the pose solver's fit
gate, the NEES/NIS intervals) and the Wilson score interval of a success rate
(campaign reports).

``probability`` is always the lower-tail probability ``P(X <= x)``: a gate of
probability 0.9999 passes a measurement that fits the noise model with that
probability.
"""

from __future__ import annotations

import functools
import math

from scipy.special import chdtri, ndtri

__all__ = ["chi2_quantile", "wilson_interval"]


@functools.lru_cache(maxsize=512)  # a gate asks for the same few quantiles on every fix
def chi2_quantile(probability: float, dof: int) -> float:
    """``x`` with ``P(X <= x) = probability`` for ``X ~ chi-square(dof)``."""
    if not (isinstance(probability, float) and 0.0 < probability < 1.0):
        raise ValueError(f"probability must be a float in (0, 1), got {probability!r}")
    if isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
        raise ValueError(f"dof must be a positive integer, got {dof!r}")
    # chdtri(k, q) = x with P(X > x) = q
    return float(chdtri(dof, 1.0 - probability))


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``.

    ``(c - h, c + h) / (1 + z^2/n)`` with ``c = p + z^2/(2n)``,
    ``h = z sqrt(p (1 - p)/n + z^2/(4 n^2))`` and ``z`` the two-sided normal
    quantile of ``confidence`` (Wilson 1927; Brown, Cai and DasGupta 2001
    recommend it over the normal approximation for the small and extreme
    rates campaigns give). ``(0, 1)`` for ``n = 0``.
    """
    for name, v in (("successes", successes), ("n", n)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
    if successes > n:
        raise ValueError(f"successes = {successes} cannot exceed n = {n}")
    if not (isinstance(confidence, float) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be a float in (0, 1), got {confidence!r}")
    if n == 0:
        return 0.0, 1.0
    z = float(ndtri(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = p + z * z / (2.0 * n)
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    lo = 0.0 if successes == 0 else (centre - half) / denom  # exactly 0 and 1 at the ends (no rounding)
    hi = 1.0 if successes == n else (centre + half) / denom
    return lo, hi
