"""Value types the loop passes between its rooms: what a controller knows
(:class:`NavState`), what a step delivered (:class:`StepResult`, with the
vision fixes, detections and navigation events of the step:
:class:`FixDelivery`, :class:`MarkerDetection`, :class:`NavEvent`), how an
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

from landsim.scenario import Scenario
from landsim.world.dynamics import Controls, TruthState

__all__ = [
    "NavState",
    "Controller",
    "Outcome",
    "MarkerDetection",
    "FixDelivery",
    "NavEvent",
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
    """A landing controller: the baseline autopilot, a trained policy, ...

    A controller that can abandon an approach says so with a non-empty
    ``go_around_reason`` attribute (optional: controllers without one never
    go around); :meth:`landsim.sim.Simulation.run` then flies it on for
    :data:`landsim.sim.GO_AROUND_CLIMB_S` and ends the episode as
    :attr:`Outcome.GO_AROUND` unless something touched the ground meanwhile.
    """

    def reset(self, scenario: Scenario) -> None: ...

    def act(self, nav: NavState) -> Controls: ...


class Outcome(str, enum.Enum):
    """How an episode ended (``RUNNING`` until it does)."""

    RUNNING = "running"
    LANDED = "landed"
    CRASHED = "crashed"
    TIMEOUT = "timeout"
    #: the controller abandoned the approach and climbed away (not landed, not a crash)
    GO_AROUND = "go-around"
    OUT_OF_BOUNDS = "out-of-bounds"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class MarkerDetection:
    """One marker the vision solver used for a frame's pose."""

    marker_id: int
    #: (2,) image of the marker centre [px, OpenCV convention: u right, v down],
    #: as the solver used it (corrected for the ellipse-centre offset)
    uv_px: np.ndarray


@dataclass(frozen=True)
class FixDelivery:
    """One vision fix that reached the filter in a step, and the filter's verdict.

    What the aircraft knows of the fix (no truth): the measured attitude and
    position, how it was measured, and whether the filter's gate let it in.
    """

    t_s: float  #: when the image was taken, s
    t_delivered_s: float  #: when the fix reached the filter (one camera latency later), s
    R_WA: np.ndarray  #: (3, 3) measured attitude (p_W = R_WA p_A), including an injected wrong-fix fault
    pos_W_m: np.ndarray  #: (3,) measured CG position in W, m
    n_markers: int  #: markers the pose was solved from
    rms_px: float  #: reprojection RMS of the solver, px
    accepted: bool  #: fused (True) or rejected by the filter
    reason: str  #: the filter's reason: "" accepted, "recovery" accepted after a gate recovery, "gate", "too_old"
    nis: float  #: normalised innovation squared (6 dof; nan if too old)


@dataclass(frozen=True)
class NavEvent:
    """Something that happened to the navigation in a step (a fault injected, a fix rejected)."""

    t_s: float  #: when it happened (a rejected fix: when it was delivered), s
    kind: str  #: "imu_bias_step", "wrong_fix" (injected faults) or "fix_rejected"
    text: str  #: one line for a log or a report


@dataclass(frozen=True)
class StepResult:
    """What one step returns: the states, the outcome so far, and what the
    step's sensors and navigation delivered (empty when nothing, and always
    empty with ``navigation="truth"``)."""

    truth: TruthState
    nav: NavState
    outcome: Outcome
    frame: object | None = None  #: landsim.sensing.camera_rig.CameraFrame when a camera frame was taken this step
    #: the controls the dynamics applied during the step (after clipping); None for the first state
    controls: Controls | None = None
    #: vision fixes delivered to the filter during the step (fused or rejected), oldest first
    vision_fixes: tuple[FixDelivery, ...] = ()
    #: True when the vision ran on this step's frame (in range, camera working, an image to look at)
    frame_measured: bool = False
    #: the markers the solver used for this step's frame's pose; () when the frame was not measured or gave no pose
    detections: tuple[MarkerDetection, ...] = ()
    #: navigation events of the step (injected faults, rejected fixes), in time order
    events: tuple[NavEvent, ...] = ()

    @property
    def done(self) -> bool:
        return self.outcome is not Outcome.RUNNING
