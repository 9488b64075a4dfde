"""Wind: the scenario's discrete gusts (:class:`GustModel`), the low-altitude
turbulence of MIL-F-8785C (:class:`DrydenTurbulence`) and the settings of
JSBSim's own turbulence (:class:`TurbulenceConfig`). The core loop sets the
steady wind, the gust along it and the turbulence on the dynamics every
control step.

Why landsim draws the turbulence itself: JSBSim's MIL-F-8785C models
(``atmosphere/turb-type`` 3 and 4, ``FGWinds::Turbulence``) are evaluated on
the altitude above *sea level*. Above 1,000 ft (305 m) ASL they blend into,
and above 2,000 ft (610 m) ASL they become, the medium/high-altitude model:
1,750 ft scale lengths and the probability-of-exceedance intensity (``severity``),
whatever the aircraft's height above the field and whatever ``W20``. An
approach 20 m above a field at 2,300 m elevation then flew through 2-6 m/s
up-draughts lasting tens of seconds (measured: seed 2793207777518382835 of
``campaigns/envelope-truth``-like draws), where the standard's low-altitude
model gives sigma_w = 0.1 W20 = 0.33 m/s at W20 = 3.3 m/s. The standard
defines the low-altitude model on the height above ground, which is what
:class:`DrydenTurbulence` uses (``turbulence = "milspec"``). JSBSim's own
Tustin model stays available as ``turbulence = "tustin"`` (valid for fields
near sea level only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GustModel",
    "DrydenTurbulence",
    "TurbulenceConfig",
]

FT = 0.3048


class GustModel:
    """Random discrete 1-cosine gusts along the wind direction.

    Gust start times are a Poisson process with mean interval
    ``interval_s``; each gust lasts ``length_s`` and peaks at
    ``amplitude_mps`` times a random factor in [0.5, 1]. All events are drawn
    at construction, so the wind at any time is a pure function of the seed.
    """

    def __init__(self, rng: np.random.Generator, *, amplitude_mps: float, interval_s: float, length_s: float, horizon_s: float):
        self.length_s = float(length_s)
        starts, peaks = [], []
        t = 0.0
        while amplitude_mps > 0.0:
            t += float(rng.exponential(interval_s))
            if t >= horizon_s:
                break
            starts.append(t)
            peaks.append(amplitude_mps * float(rng.uniform(0.5, 1.0)))
        self.starts_s = np.array(starts)
        self.peaks_mps = np.array(peaks)

    def __call__(self, t_s: float) -> float:
        """Gust speed (m/s, along the wind) at time ``t_s``."""
        if self.starts_s.size == 0:
            return 0.0
        tau = t_s - self.starts_s
        active = (tau >= 0.0) & (tau < self.length_s)
        if not active.any():
            return 0.0
        return float(np.sum(self.peaks_mps[active] * 0.5 * (1.0 - np.cos(2.0 * math.pi * tau[active] / self.length_s))))


@dataclass(frozen=True)
class TurbulenceConfig:
    """JSBSim turbulence settings (see landsim.scenario.Wind). ``model`` is
    ``none`` for the dynamics when landsim draws the turbulence itself."""

    model: str = "none"
    w20_mps: float = 0.0
    severity: int = 3
    seed: int = 0


class DrydenTurbulence:
    """MIL-F-8785C low-altitude turbulence (sec. 3.7.3, figs. 10 and 11) on the
    height above ground, as a wind in W, advanced once per control step.

    With ``h`` the height above ground in ft, clipped to [10, 1000] ft::

        L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2        (scale lengths, ft)
        sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

    ``u`` is along the mean wind (the runway axis in calm air), ``v`` across it,
    ``w`` down. Each component is a first-order Gauss-Markov process with the
    Dryden variance and integral scale -- ``L_u`` for ``u``, ``L/2`` for the
    transverse ``v`` and ``w`` (the forms of MIL-STD-1797A quoted by Yeager,
    NASA CR-1998-206937, eq. 30-32) -- discretised exactly over the step:
    ``z' = a z + sqrt(1 - a^2) n``, ``a = exp(-V dt / L)``, ``n ~ N(0, 1)``, and the
    component is ``sigma(h) z``. The unit processes ``z`` start from their
    stationary distribution, so the first second is as turbulent as the
    rest, and scaling them by ``sigma(h)`` keeps the variance right while the
    aircraft descends. The rotary gusts (p, q, r) are not modelled.

    Args:
        rng: the episode's turbulence stream.
        w20_mps: wind speed at 20 ft (6.1 m), which sets the intensity (MIL-F-8785C:
            15 / 30 / 45 kt = 7.7 / 15.4 / 23.2 m/s for light / moderate / severe).
        direction_W: unit vector of the mean wind (the air's velocity) in W, or
            None in calm air (``u`` along W x).
    """

    def __init__(self, rng: np.random.Generator, *, w20_mps: float, direction_W=None):
        self.rng = rng
        self.sigma_w_mps = 0.1 * float(w20_mps)
        d = np.zeros(2) if direction_W is None else np.asarray(direction_W, dtype=float)[:2]
        n = float(np.hypot(d[0], d[1]))
        self._u_dir = d / n if n > 1e-9 else np.array([1.0, 0.0])
        self._z = rng.standard_normal(3)

    @staticmethod
    def scales(height_m: float, w20_mps: float) -> tuple[float, float, float, float]:
        """``(L_u, L_w, sigma_u, sigma_w)`` in m and m/s at ``height_m`` above ground."""
        h = min(max(height_m / FT, 10.0), 1000.0)
        k = 0.177 + 0.000823 * h
        sigma_w = 0.1 * float(w20_mps)
        return h / k**1.2 * FT, h * FT, sigma_w / k**0.4, sigma_w

    def wind_W(self, height_m: float) -> np.ndarray:
        """The turbulence wind in W (m/s) now, at ``height_m`` above ground."""
        _, _, s_u, s_w = self.scales(height_m, 10.0 * self.sigma_w_mps)
        u, v, w = s_u * self._z[0], s_u * self._z[1], s_w * self._z[2]
        cx, cy = self._u_dir
        return np.array([cx * u - cy * v, cy * u + cx * v, w])

    def advance(self, *, height_m: float, airspeed_mps: float, dt_s: float) -> None:
        """Advance the processes by ``dt_s`` flown at ``airspeed_mps`` at ``height_m``."""
        L_u, L_w, _, _ = self.scales(height_m, 10.0 * self.sigma_w_mps)
        travel = max(airspeed_mps, 1.0) * dt_s
        a = np.exp(-travel / np.array([L_u, 0.5 * L_u, 0.5 * L_w]))
        self._z = a * self._z + np.sqrt(1.0 - a * a) * self.rng.standard_normal(3)
