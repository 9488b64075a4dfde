"""Judging a flight: the landing's success bounds and the touchdown record.

What judges the flight reads the truth (the touchdown as JSBSim saw it); the
aircraft's own systems never import this module. One definition, used by
``summary.json`` (:mod:`landsim.io.report`), the Gymnasium env's
``info["touchdown"]`` and ``info["is_success"]``, ``policies/evaluate.py`` and
the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from landsim.world.dynamics import Touchdown

__all__ = ["SuccessBounds", "PROJECT_BOUNDS", "NO_TOUCHDOWN_MARGIN", "touchdown_record"]


@dataclass(frozen=True)
class SuccessBounds:
    """A landing within bounds: outcome ``landed`` and the first gear contact
    within ``along_m`` / ``across_m`` of the aim point (absolute), with a sink
    rate of at most ``sink_rate_mps``."""

    along_m: float = 10.0
    across_m: float = 2.0
    sink_rate_mps: float = 1.0

    def __post_init__(self) -> None:
        for name in ("along_m", "across_m", "sink_rate_mps"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"SuccessBounds.{name} = {v!r} must be a positive number")

    def contains(self, outcome: str, touchdown: Mapping[str, Any] | None) -> bool:
        """True for a landing within the bounds (``touchdown`` as :func:`touchdown_record` gives it)."""
        return (
            outcome == "landed"
            and touchdown is not None
            and abs(touchdown["along_m"]) <= self.along_m
            and abs(touchdown["across_m"]) <= self.across_m
            and touchdown["sink_rate_mps"] <= self.sink_rate_mps
        )

    def margin(self, outcome: str, touchdown: Mapping[str, Any] | None) -> float:
        """How far inside the bounds a flight ended: the smallest normalised
        distance to any bound,

            min(1 - |along|/along_m, 1 - |across|/across_m, 1 - sink/sink_rate_mps),

        1 at the aim point with no sink, 0 on a bound, negative outside
        (-1: twice the bound). A touchdown whose outcome is not ``landed``
        (a crash) is at most 0; a flight that never touched down (timeout,
        out of the approach box, interrupted) is :data:`NO_TOUCHDOWN_MARGIN`.
        ``contains`` is true exactly when the outcome is ``landed`` and the
        margin is >= 0. The failure search minimises it.
        """
        if touchdown is None:
            return NO_TOUCHDOWN_MARGIN
        m = min(1.0 - abs(touchdown["along_m"]) / self.along_m,
                1.0 - abs(touchdown["across_m"]) / self.across_m,
                1.0 - touchdown["sink_rate_mps"] / self.sink_rate_mps)
        if outcome != "landed":
            m = min(m, 0.0) - 1e-9  # out of bounds even when the touchdown figures are inside
        return float(m)


#: :meth:`SuccessBounds.margin` of a flight that never touched down.
NO_TOUCHDOWN_MARGIN = -1.0


#: The project's acceptance bounds: |along| <= 10 m, |across| <= 2 m, sink <= 1 m/s.
PROJECT_BOUNDS = SuccessBounds()


def touchdown_record(td: Touchdown) -> dict[str, Any]:
    """The touchdown as plain data: time, CG relative to the aim point (``along_m``
    + beyond it, ``across_m`` + right of the centre line), sink rate, speeds,
    attitude in degrees and the gear units that touched first."""
    return {
        "time_s": float(td.t_s),
        "along_m": float(td.pos_W_m[0]),
        "across_m": float(td.pos_W_m[1]),
        "sink_rate_mps": float(td.sink_rate_mps),
        "groundspeed_mps": float(td.groundspeed_mps),
        "airspeed_mps": float(td.airspeed_mps),
        "pitch_deg": math.degrees(td.pitch_rad),
        "roll_deg": math.degrees(td.roll_rad),
        "yaw_deg": math.degrees(td.yaw_rad),
        "gear_units": list(td.gear_units),
    }
