"""The simulation clock: one time base in seconds, stepped at the physics rate.

JSBSim integrates at :data:`PHYSICS_HZ`; every sensor and control rate is an
integer divisor of it, and a time on the clock maps to the physics step
:func:`step_index`.
"""

from __future__ import annotations

__all__ = ["PHYSICS_HZ", "PHYSICS_DT_S", "step_index"]

#: JSBSim integration rate; every sensor rate must divide it.
PHYSICS_HZ = 120
#: One physics step, s.
PHYSICS_DT_S = 1.0 / PHYSICS_HZ


def step_index(t_s: float) -> int:
    """Physics step index of a time on the simulation clock."""
    return int(round(float(t_s) * PHYSICS_HZ))
