"""Fault detection for the navigation filter: is a run of gated-out
measurements the filter's fault (a bias jump) or the sensor's?

When the Mahalanobis gate rejects every measurement of one kind, either the
sensor is wrong (an outlier, a burst of them, a jumped receiver) or the
filter has lost track -- most often because an IMU bias stepped faster than
its random walk can follow. The two leave different marks on the rejected
innovations. While the gate is closed the filter runs open loop for that
kind, so a bias jump ``delta_b`` at an unknown time ``t_s`` makes the
innovations grow from zero along a known signature (a *ramp*: the attitude
error of a gyro bias jump is ``-delta_b_g (t - t_s)``; the velocity error of
an accelerometer jump ``-R delta_b_a (t - t_s)``, its position error half that
times ``t - t_s``). A wrong fix, a burst of identical wrong fixes or a GNSS
jump is a step: it does not start at zero and does not grow. This is the
generalised likelihood ratio test of Willsky and Jones (1976, "A generalized
likelihood ratio approach to the detection and estimation of jumps in linear
systems", IEEE Trans. Automatic Control 21(1)), in its simplest setting: the
filter's own gain is absent from the signature because no rejected
measurement was fused.

:func:`fit_bias_jump` fits the signature to a run of rejected innovations:
for each onset time on a grid between the last accepted measurement and the
first rejected one, the jump's parameters by weighted least squares (weights
the innovation covariances ``S_k``), keeping the onset of the smallest
chi-square. The run is *consistent* when that chi-square lies within the
chi-square quantile of its degrees of freedom and the parameters are
physically plausible (below stated bounds); members that do not fit are
dropped one at a time (the worst first) while at least two thirds remain.
A run is only recovered from if its newest member belongs to the consistent
set: a measurement that disagrees with the run is rejected.

A run that is not a bias jump but persists -- vision fixes that agree with
each other about one offset from the filter for a second or more -- finally
overrules the filter (:func:`fit_step`): whatever put the filter off (an
error injected into it, a drift during an outage it did not model), no
attitude sensor is left to tell it otherwise, and a filter that never
listens again is worse than one that does. A burst of identical wrong fixes
shorter than that is rejected whole; a longer one is taken (see
:class:`landsim.nav.filter.FilterConfig`, ``recovery_step_s``).

The signatures, in the jump's parameters ``(s, c)`` (``tau = t - t_s``; ``s``
the attitude error rate, rad/s in the body frame A, i.e. minus the gyro
bias jump; ``c`` the velocity error rate, m/s^2 in W, i.e. minus the
accelerometer jump rotated to W; ``T = -R [f]x`` the tilt's effect on the
velocity error rate, ``f`` the specific force in A)::

    attitude  z_k = tau s
    velocity  z_k = T s tau^2 / 2 + c tau
    pose      z_k = [tau s ; T s tau^3 / 6 + c tau^2 / 2]

(a gyro jump seen by GNSS velocity alone, before the target is in view,
tilts the aircraft's idea of gravity: the velocity error grows as tau^2.)
What a kind cannot observe (the accelerometer from attitude fixes, the yaw
rate from velocity) is held at zero by a prior of one bound's width on each
parameter, and the degrees of freedom count only what the data determine
(the trace of the fit's hat matrix). The weights treat the innovations as
independent, which their common prior part is not: the test is then the
more permissive for a real jump, while a step of the size a gate rejects
still misses the ramp by many sigma.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from landsim.stats import chi2_quantile

__all__ = ["KINDS", "STEP_KINDS", "JumpFit", "signature", "fit_bias_jump", "fit_step"]

#: measurement kinds with a bias-jump signature (position and height have none:
#: a GNSS or barometer that disagrees with a confident filter is taken to be wrong)
KINDS = ("attitude", "velocity", "pose")
#: kinds whose persistent, consistent disagreement (:func:`fit_step`) finally overrules
#: the filter: vision, the attitude sensor. Not velocity or position: a jumped GNSS must
#: not pull a filter that vision holds.
STEP_KINDS = ("attitude", "pose")
_GRID = 24  # onset times tried per fit (log-spaced back from the first member), then refined
_REFINE = 30  # golden-section steps between the best grid point's neighbours
_GOLD = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class JumpFit:
    """The bias-jump hypothesis fitted to a run of rejected innovations."""

    kind: str
    onset_s: float  #: the fitted onset time t_s
    params: np.ndarray  #: (6,) (s, c), see the module docstring; for a step (:func:`fit_step`) the (m,) offset
    cov: np.ndarray  #: covariance of ``params`` (weighted least squares with the prior)
    chi2: float  #: of the fit at ``onset_s``
    dof: int  #: its degrees of freedom, m n - (parameters the data determine) - 1
    used: tuple[int, ...]  #: the run members in the consistent set (indices into the run given)


def signature(kind: str, tau: float, R_WA=None, f_A=None) -> np.ndarray:
    """(m, 6) design matrix of ``kind`` at ``tau`` s after the onset: the innovation
    ``z = A (s, c)`` (see the module docstring). ``R_WA`` and ``f_A`` (the nominal
    attitude and the specific force in A) give the tilt's effect on velocity and
    position; without them it is left out."""
    I3 = np.eye(3)
    tilt = np.zeros((3, 3))  # d(velocity error rate) / d(attitude error) = -R [f]x
    if R_WA is not None and f_A is not None:
        fx = np.array([[0.0, -f_A[2], f_A[1]], [f_A[2], 0.0, -f_A[0]], [-f_A[1], f_A[0], 0.0]])
        tilt = -(np.asarray(R_WA) @ fx)
    if kind == "attitude":
        return np.hstack([tau * I3, np.zeros((3, 3))])
    if kind == "velocity":
        return np.hstack([tilt * (tau * tau / 2.0), tau * I3])
    if kind == "pose":
        return np.vstack([np.hstack([tau * I3, np.zeros((3, 3))]),
                          np.hstack([tilt * (tau**3 / 6.0), 0.5 * tau * tau * I3])])
    raise ValueError(f"no bias-jump signature for kind {kind!r}: use one of {KINDS}")


def _fit_at(kind, onset, t, z, W, R_WA, f_A, prior):
    """(params, cov, chi2, per-member normalised residuals, effective parameter count) of
    the jump starting at ``onset``; ``prior`` (6,) is the precision of a zero-mean prior
    on the parameters (what the kind cannot observe stays at zero)."""
    A = np.stack([signature(kind, float(tk - onset), R_WA, f_A) for tk in t])  # (n, m, 6)
    AtW = np.einsum("kmp,kmq->kpq", A, W)  # A_k^T W_k  (n, 6, m)
    N = np.einsum("kpm,kmq->pq", AtW, A)
    r = np.einsum("kpm,km->p", AtW, z)
    try:
        cov = np.linalg.inv(N + np.diag(prior))
    except np.linalg.LinAlgError:
        return None
    params = cov @ r
    e = z - np.einsum("kmp,p->km", A, params)
    per = np.einsum("km,kmq,kq->k", e, W, e)
    p_eff = float(np.trace(cov @ N))  # the hat matrix's trace: parameters the data determine
    return params, cov, float(per.sum()), per, p_eff


def fit_step(t, z, S, *, probability: float) -> JumpFit | None:
    """The consistent constant offset of a run of rejected innovations, or None.

    The fallback for a run that is not a bias jump but persists: innovations
    that agree with each other about one offset ``z_k = a`` (weighted mean,
    chi-square about it within the quantile of ``probability``; members that
    do not fit dropped as in :func:`fit_bias_jump`, the newest always kept).
    ``params`` is ``a`` (m,), ``onset_s`` nan."""
    t = np.asarray(t, dtype=float)
    z = np.asarray(z, dtype=float)
    W = np.linalg.inv(np.asarray(S, dtype=float))
    keep = list(range(t.size))
    m = z.shape[1]
    while len(keep) >= max(2, math.ceil(2 * t.size / 3)):
        zk, Wk = z[keep], W[keep]
        cov = np.linalg.inv(Wk.sum(axis=0))
        a = cov @ np.einsum("kmq,kq->m", Wk, zk)
        e = zk - a
        per = np.einsum("km,kmq,kq->k", e, Wk, e)
        dof = m * (len(keep) - 1)
        if per.sum() <= chi2_quantile(probability, dof):
            return JumpFit("step", math.nan, a, cov, float(per.sum()), dof, tuple(keep))
        worst = int(np.argmax(per))
        if keep[worst] == t.size - 1:
            return None
        del keep[worst]
    return None


def fit_bias_jump(kind: str, t, z, S, *, t_from: float, probability: float, max_params, R_WA=None, f_A=None,
                  ) -> JumpFit | None:
    """The consistent bias-jump fit of a run of rejected innovations, or None.

    Args:
        kind: "attitude", "velocity" or "pose".
        t: (n,) times of the run's measurements, oldest first (the last one is the newest).
        z: (n, m) their innovations (measured minus predicted), at rejection.
        S: (n, m, m) their innovation covariances.
        t_from: the last time the filter agreed with this kind (its last accepted
            measurement, or the filter's start): the onset lies in ``[t_from, t[0]]``.
        probability: chi-square probability of the consistency test.
        max_params: (6,) bounds on ``|(s, c)|`` (plausibility of the jump; also the prior's width).
        R_WA, f_A: the nominal attitude and specific force (pose only; see :func:`signature`).

    Returns the fit over the consistent subset (``used``), which always holds
    the newest member; None when no subset of at least two thirds of the run
    that holds the newest member fits.
    """
    t = np.asarray(t, dtype=float)
    z = np.asarray(z, dtype=float)
    W = np.linalg.inv(np.asarray(S, dtype=float))
    bounds = np.asarray(max_params, dtype=float)
    prior = 1.0 / bounds**2  # a jump is within its bounds (1 sigma): keeps the unobservable parameters at 0
    keep = list(range(t.size))
    m = z.shape[1]
    while len(keep) >= max(2, math.ceil(2 * t.size / 3)):
        tk, zk, Wk = t[keep], z[keep], W[keep]
        span = tk[0] - t_from
        onsets = [t_from] if span <= 1e-3 else [tk[0] - d for d in np.geomspace(1e-3, span, _GRID)]
        fits = [_fit_at(kind, onset, tk, zk, Wk, R_WA, f_A, prior) for onset in onsets]
        chi = [np.inf if f is None else f[2] for f in fits]
        i = int(np.argmin(chi))
        if not np.isfinite(chi[i]):
            return None
        onset, fit = onsets[i], fits[i]
        if len(onsets) > 1:  # refine between the grid neighbours (golden section: chi2 is smooth in the onset)
            lo, hi = onsets[min(i + 1, len(onsets) - 1)], onsets[max(i - 1, 0)]  # the grid runs backwards in time
            for _ in range(_REFINE):
                a, b = hi - _GOLD * (hi - lo), lo + _GOLD * (hi - lo)
                fa, fb = _fit_at(kind, a, tk, zk, Wk, R_WA, f_A, prior), _fit_at(kind, b, tk, zk, Wk, R_WA, f_A, prior)
                if fa is not None and (fb is None or fa[2] <= fb[2]):
                    hi = b
                    if fa[2] < fit[2]:
                        onset, fit = a, fa
                else:
                    lo = a
                    if fb is not None and fb[2] < fit[2]:
                        onset, fit = b, fb
        params, cov, chi2, per, p_eff = fit
        dof = int(m * len(keep) - math.ceil(p_eff - 1e-6) - 1)
        if dof >= 1 and chi2 <= chi2_quantile(probability, dof):
            if np.all(np.abs(params) <= bounds):
                return JumpFit(kind, float(onset), params, cov, chi2, dof, tuple(keep))
            return None  # a consistent run, but of a jump no sensor makes: the sensor's fault
        worst = int(np.argmax(per))
        if keep[worst] == t.size - 1:
            return None  # the newest disagrees with the rest
        del keep[worst]
    return None
