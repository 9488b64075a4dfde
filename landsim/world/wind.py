"""Wind: the scenario's discrete gusts (:class:`GustModel`) and JSBSim's
turbulence settings (:class:`TurbulenceConfig`). The steady wind and the gust
along it are set on the dynamics by the core loop; JSBSim adds the turbulence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GustModel",
    "TurbulenceConfig",
]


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
    """JSBSim turbulence settings (see landsim.scenario.Wind)."""

    model: str = "none"
    w20_mps: float = 0.0
    severity: int = 3
    seed: int = 0
