"""Chi-square quantiles: the one spelling used by every gate and consistency
interval (the filter's Mahalanobis gate, the pose solver's fit gate, the
NEES/NIS intervals).

``probability`` is always the lower-tail probability ``P(X <= x)``: a gate of
probability 0.9999 passes a measurement that fits the noise model with that
probability.
"""

from __future__ import annotations

import functools

from scipy.special import chdtri

__all__ = ["chi2_quantile"]


@functools.lru_cache(maxsize=512)  # a gate asks for the same few quantiles on every fix
def chi2_quantile(probability: float, dof: int) -> float:
    """``x`` with ``P(X <= x) = probability`` for ``X ~ chi-square(dof)``."""
    if not (isinstance(probability, float) and 0.0 < probability < 1.0):
        raise ValueError(f"probability must be a float in (0, 1), got {probability!r}")
    if isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
        raise ValueError(f"dof must be a positive integer, got {dof!r}")
    # chdtri(k, q) = x with P(X > x) = q
    return float(chdtri(dof, 1.0 - probability))
