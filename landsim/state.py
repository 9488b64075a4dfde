"""Value types the loop passes between its rooms: what a controller knows
(:class:`NavState`), what a step delivered (:class:`StepResult`), how an
episode ended (:class:`Outcome`) and what a controller is (:class:`Controller`).

They live below the core loop (:mod:`landsim.sim`), the navigator
(:mod:`landsim.nav`), the controllers and the shells, so that all of them can
share them without importing one another.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from landsim.world.dynamics import Controls, TruthState
from landsim.scenario import Scenario

__all__ = [
    "NavState",
    "Controller",
    "Outcome",
    "StepResult",
]


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


@dataclass(frozen=True)
class NavState:
    """What a controller knows about the aircraft (SI, W and A frames)."""

    t_s: float
    pos_W_m: np.ndarray  #: (3,) position; z = -height above the runway
    vel_W_mps: np.ndarray  #: (3,) ground velocity
    yaw_rad: float  #: heading relative to the runway axis
    pitch_rad: float
    roll_rad: float
    rate_A_radps: np.ndarray  #: (3,) body rates p, q, r
    airspeed_mps: float
    on_ground: bool
    #: (3,) 1-sigma of the attitude estimate (roll, pitch, yaw), rad; zeros for the truth
    attitude_sigma_rad: np.ndarray = field(default_factory=lambda: _ZERO3)
    #: (3,) 1-sigma of the position estimate in W, m; zeros for the truth
    pos_sigma_m: np.ndarray = field(default_factory=lambda: _ZERO3)

    @staticmethod
    def from_truth(s: TruthState) -> "NavState":
        return NavState(
            t_s=s.t_s,
            pos_W_m=s.pos_W_m,
            vel_W_mps=s.vel_W_mps,
            yaw_rad=s.yaw_rad,
            pitch_rad=s.pitch_rad,
            roll_rad=s.roll_rad,
            rate_A_radps=s.rate_A_radps,
            airspeed_mps=s.airspeed_mps,
            on_ground=s.on_ground,
        )


class Controller(Protocol):
    """A landing controller: the baseline autopilot, a trained policy, ..."""

    def reset(self, scenario: Scenario) -> None: ...

    def act(self, nav: NavState) -> Controls: ...


class Outcome(str, enum.Enum):
    """How an episode ended (``RUNNING`` until it does)."""

    RUNNING = "running"
    LANDED = "landed"
    CRASHED = "crashed"
    TIMEOUT = "timeout"
    OUT_OF_BOUNDS = "out-of-bounds"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class StepResult:
    """What one step returns."""

    truth: TruthState
    nav: NavState
    outcome: Outcome
    frame: object | None = None  #: landsim.sensing.camera_rig.CameraFrame when a camera frame was taken this step

    @property
    def done(self) -> bool:
        return self.outcome is not Outcome.RUNNING
