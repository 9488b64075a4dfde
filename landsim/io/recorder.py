"""Rerun recordings of landsim episodes: written while an episode flies, replayed after.

:class:`Recorder` writes one episode to a ``.rrd`` file that the stock
``rerun`` viewer opens (rerun-sdk 0.41). Everything is logged on one timeline,
``"sim"``: the simulation clock, as a duration in seconds. The simulation core
does not import this module; a shell (the CLI, the Gymnasium env, a script, a
test) hands each :class:`landsim.state.StepResult` to the recorder, which
takes from it the camera frame, the vision fixes, the detections and the
navigation events of the step::

    with Recorder("run.rrd", scenario=sc) as rec:
        r = sim.reset()
        rec.log_reset(r)
        ctl.reset(sc)
        while not r.done:
            c = ctl.act(r.nav)
            r = sim.step(c)
            rec.log_step(r, c)
        rec.close(summarise(sim, controller="baseline"))

Entity tree (W: runway frame of DESIGN.md, x along the landing direction,
y right, z down; angles in the series are degrees)::

    world                            view coordinates FRD (static)
    world/runway                     runway surface (Mesh3D, static)
    world/runway/markings            edges, centre line, threshold (LineStrips3D, static)
    world/glide_path                 glide path to the aim point (LineStrips3D, static)
    world/target/board               board outline (LineStrips3D, static)
    world/target/markers             marker centres labelled with their IDs (Points3D, static)
    world/aircraft                   true pose: R_WA and CG position (Transform3D, every step); body axes
    world/aircraft/body              flying-wing outline (Mesh3D, static)
    world/chase                      viewpoint behind the aircraft for the "chase" view (Pinhole + Transform3D)
    world/track                      flown CG path so far (LineStrips3D, every TRACK_LOG_S)
    world/estimate                   estimated pose (Transform3D, when given)
    world/estimate/body              its outline (Mesh3D, static)
    world/camera                     camera pose: R_WC and optical centre (Transform3D, every frame)
    world/camera/image               Pinhole (K, size) every frame; JPEG image when rendered
    world/camera/image/detections    detected marker centres with IDs (Points2D, when given)
    world/camera/image/projected     true marker centres through the true camera (Points2D)
    world/camera/image/reprojected   marker centres through the solver's pose (Points2D, when given)
    series/attitude/{roll,pitch,yaw}/{truth,vision,estimate}            [deg]
    series/attitude_error/{roll,pitch,yaw}/{vision,estimate,sigma}     [deg]; sigma = [+1, -1] sigma
    series/path/height               CG height above the runway [m]
    series/path/deviation            [above the glide path, right of the centre line] [m]
    series/path/touchdown            marker: height at the first gear contact
    series/path/fault                marker: height at each warning / error event
    series/speed                     [airspeed, ground speed, sink rate] [m/s]
    series/controls                  [elevator, aileron, rudder, throttle] (normalised, as applied)
    series/camera/focal_mm           zoom focal length [mm]
    series/camera/gimbal_deg         [pan, tilt] [deg]
    series/vision/markers            number of markers detected in a frame (when given)
    events                           TextLog: start, touchdown, outcome, faults, summary line
    scenario                         the scenario's settings (TextDocument, static)
    summary                          the run summary (TextDocument, at close)

Cost: series are logged at the control rate (every :meth:`Recorder.log_step`)
and camera poses at the camera rate, but queued and sent to Rerun as columns
every :data:`FLUSH_S` of sim time (one call per entity, not one per value).
Images are logged only when the renderer drew one (``image_every`` thins them
further), JPEG-encoded on a background thread so that the encoding overlaps
the simulation.

Files and interruption: the recording streams into a temporary file beside
the target (``.NAME.rrd.<random>.partial``) and is renamed to the target at
:meth:`Recorder.close`. Used as a context manager, the recorder is closed
however the block ends: on an exception (KeyboardInterrupt included) it logs
an ERROR event (and a fault marker) at the last logged time, logs the queued
rows and images, writes the footer and renames, then lets the exception
propagate -- the file holds the episode up to its last step. A recorder
never closed is closed the same way at interpreter exit. If the process is
killed outright, the temporary file keeps what had been sent (up to the last
flush, at most :data:`FLUSH_S` of sim time old), without a footer: read it
with ``RrdReader(path).stream()`` or ``rerun rrd verify --check-footers false``.

The scene's conventions and the viewer layout are in :mod:`landsim.io.scene`,
the image encoding in :mod:`landsim.io.encoder`; :mod:`landsim.io.replay`
opens a recording in the viewer and verifies it.
"""

from __future__ import annotations

import atexit
import math
import os
import tempfile
import uuid
from collections import deque
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import rerun as rr

from landsim.frames import R_to_euler, euler_to_R, wrap_deg
from landsim.io.encoder import ImageEncoder
from landsim.io.scene import (
    AXES,
    BODY_TRIANGLES,
    BODY_VERTICES_A_M,
    C_AIRCRAFT,
    C_DETECTION,
    C_ESTIMATE,
    C_PROJECTED,
    C_REPROJECTED,
    C_SIGMA,
    C_TRUTH,
    C_VISION,
    CHASE_FOV_Y_DEG,
    CHASE_OFFSET_W_M,
    R_W_CHASE,
    TIMELINE,
    default_blueprint,
)
from landsim.scenario import Scenario
from landsim.sensing.camera import project_points
from landsim.sensing.camera_rig import CameraFrame
from landsim.state import Outcome, StepResult
from landsim.target import Target, load_target
from landsim.validate import is_int
from landsim.world.dynamics import Controls

__all__ = ["FLUSH_S", "LEVELS", "TRACK_LOG_S", "TRACK_SAMPLE_S", "Recorder"]

#: Text-log levels Rerun knows, most severe first.
LEVELS = ("CRITICAL", "ERROR", "WARN", "INFO", "DEBUG", "TRACE")
#: Levels that also put a fault marker on the height series.
_FAULT_LEVELS = ("CRITICAL", "ERROR", "WARN")
#: Sim time between re-logs of the flown track (it is sampled every TRACK_SAMPLE_S).
TRACK_LOG_S = 0.5
TRACK_SAMPLE_S = 0.1
#: Sim time over which per-step series and poses are queued and then sent
#: to Rerun as columns (one call per entity instead of one per value).
FLUSH_S = 1.0

_UMASK = os.umask(0)
os.umask(_UMASK)




def _finite(value: Any, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{what} must be finite, got {v}")
    return v




def _attitude_deg(obj: Any, what: str) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in degrees of an object with ``roll_rad``, ``pitch_rad``
    and ``yaw_rad`` (a NavState) or with ``R_WA`` (a landsim.vision.fix.VisionFix)."""
    if all(hasattr(obj, f"{axis}_rad") for axis in AXES):
        return tuple(math.degrees(_finite(getattr(obj, f"{axis}_rad"), f"{what}.{axis}_rad")) for axis in AXES)
    if hasattr(obj, "R_WA"):
        R = np.asarray(obj.R_WA, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ValueError(f"{what}.R_WA must be a finite (3, 3) rotation matrix, got shape {R.shape}")
        yaw, pitch, roll = R_to_euler(R)
        return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)
    raise ValueError(f"{what} must have roll_rad, pitch_rad and yaw_rad (a NavState) or R_WA (a VisionFix); "
                     f"{type(obj).__name__} has neither")


def _estimate_of(estimate: Any, sigma_rad: Any) -> tuple[tuple[float, float, float], np.ndarray, np.ndarray | None]:
    """(attitude [deg], position [m, W], 1-sigma [deg] or None) of a filter estimate;
    the 1-sigma defaults to the estimate's own ``attitude_sigma_rad`` unless that is all zeros."""
    att = _attitude_deg(estimate, "estimate")
    if not hasattr(estimate, "pos_W_m"):
        raise ValueError(f"estimate must have pos_W_m (e.g. a NavState); {type(estimate).__name__} has none")
    pos = np.asarray(estimate.pos_W_m, dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise ValueError(f"estimate.pos_W_m must be 3 finite numbers, got {pos!r}")
    if sigma_rad is None:
        own = getattr(estimate, "attitude_sigma_rad", None)
        sigma_rad = own if own is not None and np.any(np.asarray(own, dtype=float) != 0.0) else None
    sigma = None
    if sigma_rad is not None:
        sigma = np.asarray(sigma_rad, dtype=float)
        if sigma.shape != (3,) or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
            raise ValueError(f"estimate_sigma_rad must be 3 finite non-negative numbers (roll, pitch, yaw), "
                             f"got {sigma!r}")
        sigma = np.degrees(sigma)
    return att, pos, sigma


def _vision_of(vision: Any, t_step_s: float) -> list[tuple[float, tuple[float, float, float]]]:
    """[(time the image was taken [s], attitude [deg])] of a vision fix (or a
    list of fixes) delivered at ``t_step_s``."""
    fixes = list(vision) if isinstance(vision, (list, tuple)) else [vision]
    out = []
    for k, fix in enumerate(fixes):
        what = "vision" if len(fixes) == 1 and fix is vision else f"vision[{k}]"
        att = _attitude_deg(fix, what)
        t_fix = _finite(getattr(fix, "t_s", t_step_s), f"{what}.t_s")
        if t_fix > t_step_s + 1e-9:
            raise ValueError(f"{what}.t_s = {t_fix} is later than the step it is logged with ({t_step_s})")
        out.append((t_fix, att))
    return out




_NO_UV = np.zeros((0, 2))



def _marker_points(points: Iterable[Any] | None, what: str) -> tuple[np.ndarray, list[str]]:
    """(N, 2) pixel positions and ID labels from ``(marker_id, uv)`` pairs or
    from objects with ``marker_id`` and ``uv_px`` (landsim.vision.detect.Detection)."""
    if points is None:
        return np.zeros((0, 2)), []
    uv, labels = [], []
    for k, item in enumerate(points):
        if hasattr(item, "marker_id") and hasattr(item, "uv_px"):
            marker_id, xy = item.marker_id, item.uv_px
        else:
            try:
                marker_id, xy = item
            except (TypeError, ValueError):
                raise ValueError(f"{what}[{k}] must be a (marker_id, uv) pair or have marker_id and uv_px, "
                                 f"got {item!r}") from None
        if not is_int(marker_id) or marker_id < 0:
            raise ValueError(f"{what}[{k}]: marker_id must be a non-negative integer, got {marker_id!r}")
        xy = np.asarray(xy, dtype=float)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ValueError(f"{what}[{k}]: uv must be 2 finite pixel coordinates, got {xy!r}")
        uv.append(xy)
        labels.append(str(int(marker_id)))
    return (np.array(uv).reshape(-1, 2), labels)




def _ns(t_s: float) -> int:
    """Seconds to integer nanoseconds, rounded as ``RecordingStream.set_time`` does."""
    return round(1e9 * t_s)


class _Queued:
    """Rows of one entity waiting to be sent with ``send_columns``: their times
    (ns) and, per field of the archetype's ``columns()``, one value per row --
    for Points2D one batch (of any length, the same for every field) per row."""

    def __init__(self, archetype: type, fields: Sequence[str]):
        self.archetype = archetype
        self.times_ns: list[int] = []
        self.values: dict[str, list] = {f: [] for f in fields}

    def columns(self):
        if self.archetype is rr.Scalars:
            rows = np.asarray(self.values["scalars"], dtype=float)
            cols = rr.Scalars.columns(scalars=rows.ravel())
            return cols.partition([rows.shape[1]] * rows.shape[0]) if rows.ndim == 2 else cols
        if self.archetype is rr.Points2D:
            lengths = [len(batch) for batch in self.values["positions"]]
            cols = rr.Points2D.columns(positions=np.concatenate(self.values["positions"]).reshape(-1, 2),
                                       labels=[label for batch in self.values["labels"] for label in batch])
            return cols.partition(lengths)
        return self.archetype.columns(**{f: np.asarray(v) for f, v in self.values.items()})

    def clear(self) -> None:
        self.times_ns.clear()
        for v in self.values.values():
            v.clear()




class Recorder:
    """Writes one episode to a Rerun recording (``.rrd``) while it flies.

    Args:
        path: the ``.rrd`` file to write (its folder must exist); an existing
            file is replaced at :meth:`close`.
        scenario: the episode's scenario (runway, glide path, name).
        target: the coded target drawn in the world; default: the scenario's.
        app_id: Rerun application id (the viewer groups recordings by it).
        recording_name: name shown in the viewer; default: the scenario name.
        jpeg_quality: JPEG quality (1-100) of logged camera images, or None
            to log them uncompressed (about 3.7 MB a frame at 1292 x 964).
        image_every: log every n-th rendered image (camera poses and
            detections are logged at every frame).

    Use it as a context manager, so that an episode stopped by an exception
    still leaves a complete file (module docstring); :meth:`close` takes the
    run summary. ``n_steps``, ``n_frames`` and ``n_images`` count what was
    logged. One recorder records one episode.

    Raises:
        ValueError: a bad argument.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        scenario: Scenario,
        target: Target | None = None,
        app_id: str = "landsim",
        recording_name: str | None = None,
        jpeg_quality: int | None = 85,
        image_every: int = 1,
    ):
        path = Path(path)
        if path.suffix != ".rrd":
            raise ValueError(f"recording path {str(path)!r} must end in .rrd")
        if not path.parent.is_dir():
            raise ValueError(f"recording path {str(path)!r}: folder {str(path.parent)!r} does not exist")
        if path.is_dir():
            raise ValueError(f"recording path {str(path)!r} is a folder")
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a landsim.scenario.Scenario, got {type(scenario).__name__}")
        if target is not None and not isinstance(target, Target):
            raise ValueError(f"target must be a landsim.target.Target or None, got {type(target).__name__}")
        if not isinstance(app_id, str) or not app_id.strip():
            raise ValueError(f"app_id must be a non-empty string, got {app_id!r}")
        if recording_name is not None and (not isinstance(recording_name, str) or not recording_name.strip()):
            raise ValueError(f"recording_name must be a non-empty string or None, got {recording_name!r}")
        if jpeg_quality is not None and (not is_int(jpeg_quality) or not 1 <= jpeg_quality <= 100):
            raise ValueError(f"jpeg_quality must be an integer in 1..100 or None, got {jpeg_quality!r}")
        if not is_int(image_every) or image_every < 1:
            raise ValueError(f"image_every must be a positive integer, got {image_every!r}")
        self.path = path
        self.scenario = scenario
        self.target = target if target is not None else load_target(scenario.runway.target)
        self.jpeg_quality = None if jpeg_quality is None else int(jpeg_quality)
        self.image_every = int(image_every)
        self._marker_labels = [str(i) for i in self.target.marker_ids]
        self._tan_gp = math.tan(math.radians(scenario.approach.glide_path_deg))

        #: counts of what was logged (camera frames, rendered images, steps)
        self.n_steps = 0
        self.n_frames = 0
        self.n_images = 0
        self._rendered = 0  # rendered frames seen (for image_every)
        self._t_s: float | None = None  # time of the last logged step or frame
        self._height_m = 0.0
        self._airborne = True
        self._ended = False
        self._started = False
        self._image_shown = False
        self._last_frame: CameraFrame | None = None
        self._track: list[np.ndarray] = []
        self._next_track_sample = 0.0
        self._next_track_log = 0.0
        self._truth_deg: deque[tuple[float, tuple[float, float, float]]] = deque(maxlen=256)
        self._queued: dict[str, _Queued] = {}
        self._encoder: ImageEncoder | None = None
        self._next_flush = FLUSH_S
        self._closed = False

        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        try:
            self._rec = rr.RecordingStream(app_id, recording_id=uuid.uuid4())
            self._rec.save(self._tmp, default_blueprint=default_blueprint())
            self._rec.set_log_tick_enabled(False)
            self._rec.set_log_time_enabled(False)
            self._rec.send_recording_name(recording_name or scenario.name)
            self._log_static()
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise
        atexit.register(self._close_at_exit)

    # ----------------------------------------------------------- context
    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc is not None and not self._closed:
            what = "interrupted by the user (KeyboardInterrupt)" if isinstance(exc, KeyboardInterrupt) else (
                f"stopped by an error: {type(exc).__name__}: {exc}")
            try:
                self.log_event(self._t_s or 0.0, f"recording {what}", level="ERROR")
            finally:
                self.close()
        else:
            self.close()
        return False

    def _close_at_exit(self) -> None:
        if not self._closed:
            try:
                self.log_event(self._t_s or 0.0, "recording closed at interpreter exit (close() was not called)",
                               level="WARN")
            finally:
                self.close()

    # ------------------------------------------------------------ static
    def _log_static(self) -> None:
        rec, sc, tgt = self._rec, self.scenario, self.target
        rw = sc.runway
        x0, x1, half = -rw.threshold_to_aim_m, rw.length_m - rw.threshold_to_aim_m, rw.width_m / 2.0
        rec.log("world", rr.ViewCoordinates.FRD, static=True)
        # ground objects sit a few cm apart in z (down) so the viewer does not z-fight them
        z_rw, z_board, z_lines = 0.03, 0.01, -0.01
        rec.log(
            "world/runway",
            rr.Mesh3D(
                vertex_positions=[[x0, -half, z_rw], [x0, half, z_rw], [x1, half, z_rw], [x1, -half, z_rw]],
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                albedo_factor=(70, 70, 75),
                face_rendering="DoubleSided",
            ),
            static=True,
        )
        rec.log(
            "world/runway/markings",
            rr.LineStrips3D(
                [
                    [[x0, -half, z_lines], [x1, -half, z_lines]],
                    [[x0, half, z_lines], [x1, half, z_lines]],
                    [[x0, 0.0, z_lines], [x1, 0.0, z_lines]],
                    [[x0, -half, z_lines], [x0, half, z_lines]],
                ],
                colors=(230, 230, 230),
                radii=0.08,
            ),
            static=True,
        )
        x_start = -sc.approach.distance_m
        rec.log(
            "world/glide_path",
            rr.LineStrips3D([[[x_start, 0.0, x_start * self._tan_gp], [0.0, 0.0, 0.0]]],
                            colors=(120, 200, 120), radii=0.02,
                            labels=[f"{sc.approach.glide_path_deg:g} deg glide path"]),
            static=True,
        )
        board = tgt.outline_W_m.copy()
        board[:, 2] = z_board
        rec.log(
            "world/target/board",
            rr.LineStrips3D([np.vstack([board, board[:1]])], colors=(255, 220, 0), radii=0.05),
            rr.Mesh3D(vertex_positions=board, triangle_indices=[[0, 1, 2], [0, 2, 3]], albedo_factor=(15, 15, 15),
                      face_rendering="DoubleSided"),
            static=True,
        )
        centres = tgt.marker_centres_W_m.copy()
        centres[:, 2] = z_lines
        rec.log(
            "world/target/markers",
            rr.Points3D(centres, labels=[str(i) for i in tgt.marker_ids], colors=(255, 255, 255),
                        radii=0.25 * tgt.marker_radius_m, show_labels=False),
            static=True,
        )
        for entity, colour in (("world/aircraft/body", C_AIRCRAFT), ("world/estimate/body", C_ESTIMATE)):
            rec.log(
                entity,
                rr.Mesh3D(vertex_positions=BODY_VERTICES_A_M, triangle_indices=BODY_TRIANGLES,
                          albedo_factor=colour, face_rendering="DoubleSided"),
                static=True,
            )
        rec.log("world/aircraft", rr.TransformAxes3D(0.5), static=True)
        # a Pinhole's axes are drawn as long as its frustum unless set
        rec.log("world/camera/image", rr.TransformAxes3D(0.3), static=True)
        rec.log("world/camera/image", rr.Pinhole.from_fields(color=(255, 220, 0)), static=True)
        chase_f_px = 450.0 / math.tan(math.radians(CHASE_FOV_Y_DEG) / 2.0)  # a 1600 x 900 view
        # styles of the 2D points (their positions and labels are logged per frame)
        for entity, colour, radius_pt, show in (("detections", C_DETECTION, 4.0, True),
                                                ("projected", C_PROJECTED, 2.0, False),
                                                ("reprojected", C_REPROJECTED, 2.5, False)):
            rec.log(f"world/camera/image/{entity}", rr.Points2D.from_fields(
                colors=[colour], radii=[rr.Radius.ui_points(radius_pt)], show_labels=show), static=True)
        rec.log("world/chase", rr.Pinhole(focal_length=chase_f_px, width=1600, height=900,
                                          image_plane_distance=0.3, color=(90, 90, 90)), static=True)

        def lines(entity: str, names: Sequence[str], colors: Sequence[tuple[int, int, int]]) -> None:
            rec.log(entity, rr.SeriesLines(names=list(names), colors=list(colors)), static=True)

        def points(entity: str, name: str, color, marker: str, size: float) -> None:
            rec.log(entity, rr.SeriesPoints(names=[name], colors=[color], markers=[marker], marker_sizes=[size]),
                    static=True)

        for a in AXES:
            lines(f"series/attitude/{a}/truth", [f"{a} truth"], [C_TRUTH])
            points(f"series/attitude/{a}/vision", f"{a} vision", C_VISION, "circle", 2.5)
            lines(f"series/attitude/{a}/estimate", [f"{a} estimate"], [C_ESTIMATE])
            points(f"series/attitude_error/{a}/vision", f"{a} vision - truth", C_VISION, "circle", 2.5)
            lines(f"series/attitude_error/{a}/estimate", [f"{a} estimate - truth"], [C_ESTIMATE])
            lines(f"series/attitude_error/{a}/sigma", ["+1 sigma", "-1 sigma"], [C_SIGMA, C_SIGMA])
        lines("series/path/height", ["CG height"], [(80, 160, 255)])
        lines("series/path/deviation", ["above glide path", "right of centre line"], [(255, 170, 60), (200, 90, 255)])
        points("series/path/touchdown", "touchdown", (60, 230, 90), "diamond", 6.0)
        points("series/path/fault", "fault", (255, 50, 50), "cross", 6.0)
        lines("series/speed", ["airspeed", "ground speed", "sink rate"],
              [(80, 160, 255), (255, 170, 60), (200, 90, 255)])
        lines("series/controls", ["elevator", "aileron", "rudder", "throttle"],
              [(80, 160, 255), (255, 170, 60), (200, 90, 255), (90, 220, 120)])
        lines("series/camera/focal_mm", ["focal length [mm]"], [(80, 160, 255)])
        lines("series/camera/gimbal_deg", ["pan [deg]", "tilt [deg]"], [(255, 170, 60), (200, 90, 255)])
        points("series/vision/markers", "markers detected", C_DETECTION, "circle", 2.5)
        rec.log("scenario", rr.TextDocument(_scenario_markdown(sc), media_type="text/markdown"), static=True)

    # --------------------------------------------------------------- API
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"the recording {str(self.path)!r} is closed")

    def _set_time(self, t_s: float) -> None:
        self._rec.set_time(TIMELINE, duration=t_s)

    def _queue(self, entity: str, t_s: float, archetype: type, **fields: Any) -> None:
        """Queue one row of ``archetype`` for ``entity`` at ``t_s`` (sent by :meth:`flush`)."""
        queued = self._queued.get(entity)
        if queued is None:
            queued = self._queued[entity] = _Queued(archetype, tuple(fields))
        queued.times_ns.append(_ns(t_s))
        for name, value in fields.items():
            queued.values[name].append(value)

    def flush(self) -> None:
        """Send the queued rows to Rerun and ask it to write them out (done
        every :data:`FLUSH_S` of sim time and at :meth:`close`)."""
        self._check_open()
        self._send_queued()
        self._rec.flush(timeout_sec=0.0)

    def _send_queued(self) -> None:
        for entity, queued in self._queued.items():
            if queued.times_ns:
                times = rr.TimeColumn(TIMELINE, duration=np.array(queued.times_ns, dtype="timedelta64[ns]"))
                self._rec.send_columns(entity, indexes=[times], columns=queued.columns())
                queued.clear()

    def log_reset(self, result: StepResult) -> None:
        """Log the episode's first state (from :meth:`Simulation.reset`), its camera
        frame and what the navigation delivered with it (as :meth:`log_step` does)."""
        self._check_open()
        if not isinstance(result, StepResult):
            raise ValueError(f"result must be a landsim.state.StepResult, got {type(result).__name__}")
        if self._started:
            raise RuntimeError("log_reset() after the episode has started: one episode per recording")
        self._start(result)
        self._log_events(result)
        self._log_state(result, controls=None)
        for t_fix, fix_deg in _vision_of(list(result.vision_fixes), result.truth.t_s):
            self._log_vision(t_fix, fix_deg)
        if result.frame is not None:
            self.log_frame(result.frame, detections=result.detections if result.frame_measured else None)

    def _log_events(self, result: StepResult) -> None:
        """The step's navigation events (injected faults, rejected fixes), as warnings."""
        for event in result.events:
            self.log_event(event.t_s, event.text, level="WARN")

    def _start(self, result: StepResult) -> None:
        self._started = True
        t = result.truth
        self.log_event(
            t.t_s,
            f"episode start: scenario '{self.scenario.name}', {-t.pos_W_m[0]:.0f} m before the aim point, "
            f"{t.height_m:.1f} m high, {t.airspeed_mps:.1f} m/s",
        )

    def log_step(
        self,
        result: StepResult,
        controls: Controls,
        *,
        estimate: Any | None = None,
        estimate_sigma_rad: Sequence[float] | np.ndarray | None = None,
        vision: Any | None = None,
        detections: Iterable[Any] | None = None,
        reprojected: Iterable[Any] | None = None,
    ) -> None:
        """Log one control step: the true pose and the series, the step's
        camera frame if it has one (see :meth:`log_frame`), and what the
        navigation delivered in it -- read from ``result``: the vision fixes
        (``result.vision_fixes``), the markers of the frame's pose
        (``result.detections``, when the vision ran on the frame) and the
        navigation events (``result.events``, as WARN events).

        Args:
            result: what :meth:`Simulation.step` returned.
            controls: the controls requested for the step; the controls series
                shows those the dynamics applied (``result.controls``, after
                clipping) when the result carries them.
            estimate: the filter's state, an object with ``roll_rad``,
                ``pitch_rad``, ``yaw_rad`` and ``pos_W_m`` (a NavState).
            estimate_sigma_rad: (3,) the filter's 1-sigma of roll, pitch, yaw;
                default: the estimate's ``attitude_sigma_rad`` if it has one
                that is not all zeros (a NavState from the filter).
            vision: instead of ``result.vision_fixes``: a vision fix delivered
                at this step, or a list of them: an object with ``R_WA`` (a
                landsim.vision.fix.VisionFix or landsim.state.FixDelivery) or
                with ``roll_rad``, ``pitch_rad``, ``yaw_rad``; its ``t_s``
                (default: the step's) is when the image was taken -- the fix
                is logged at that time and its error taken against the truth
                of that time.
            detections: instead of ``result.detections``; and ``reprojected``:
                for the step's camera frame (see :meth:`log_frame`).
        """
        self._check_open()
        if not isinstance(result, StepResult):
            raise ValueError(f"result must be a landsim.state.StepResult, got {type(result).__name__}")
        if not isinstance(controls, Controls):
            raise ValueError(f"controls must be a landsim.world.dynamics.Controls, got {type(controls).__name__}")
        if result.frame is None and (detections is not None or reprojected is not None):
            raise ValueError("detections / reprojected given for a step without a camera frame")
        t_s = _finite(result.truth.t_s, "result.truth.t_s")
        if vision is None and result.vision_fixes:
            vision = list(result.vision_fixes)
        if detections is None and result.frame_measured:
            detections = result.detections
        # check everything before logging anything
        est = None if estimate is None else _estimate_of(estimate, estimate_sigma_rad)
        if est is None and estimate_sigma_rad is not None:
            raise ValueError("estimate_sigma_rad needs an estimate")
        fixes = [] if vision is None else _vision_of(vision, t_s)
        if not self._started:
            self._start(result)
        self._log_events(result)
        self._log_state(result, controls=result.controls if result.controls is not None else controls)
        if est is not None:
            self._log_estimate(t_s, *est)
        for t_fix, fix_deg in fixes:
            self._log_vision(t_fix, fix_deg)
        if result.frame is not None:
            self.log_frame(result.frame, detections=detections, reprojected=reprojected)

    def _log_state(self, result: StepResult, *, controls: Controls | None) -> None:
        rec, s = self._rec, result.truth
        t_s = _finite(s.t_s, "truth.t_s")
        self._set_time(t_s)
        self._t_s = t_s
        self.n_steps += 1
        pos = np.asarray(s.pos_W_m, dtype=float)
        roll, pitch, yaw = math.degrees(s.roll_rad), math.degrees(s.pitch_rad), math.degrees(s.yaw_rad)
        self._truth_deg.append((t_s, (roll, pitch, yaw)))
        q = self._queue
        q("world/aircraft", t_s, rr.Transform3D, translation=pos, mat3x3=euler_to_R(s.yaw_rad, s.pitch_rad, s.roll_rad))
        q("world/chase", t_s, rr.Transform3D, translation=pos + CHASE_OFFSET_W_M, mat3x3=R_W_CHASE)
        for axis, value in zip(AXES, (roll, pitch, yaw)):
            q(f"series/attitude/{axis}/truth", t_s, rr.Scalars, scalars=value)
        height = -float(pos[2])
        self._height_m = height
        above_gp = height - max(-float(pos[0]) * self._tan_gp, 0.0)
        q("series/path/height", t_s, rr.Scalars, scalars=height)
        q("series/path/deviation", t_s, rr.Scalars, scalars=(above_gp, float(pos[1])))
        q("series/speed", t_s, rr.Scalars, scalars=(s.airspeed_mps, s.groundspeed_mps, float(s.vel_W_mps[2])))
        if controls is not None:
            q("series/controls", t_s, rr.Scalars,
              scalars=(controls.elevator, controls.aileron, controls.rudder, controls.throttle))
        # flown track: sampled every TRACK_SAMPLE_S, re-logged every TRACK_LOG_S and at the end
        if t_s >= self._next_track_sample:
            self._track.append(pos.copy())
            self._next_track_sample = t_s + TRACK_SAMPLE_S
        if t_s >= self._next_track_log or result.done:
            rec.log("world/track", rr.LineStrips3D([np.vstack([*self._track, pos])], colors=C_AIRCRAFT,
                                                   radii=0.015))
            self._next_track_log = t_s + TRACK_LOG_S
        if self._airborne and s.on_ground:
            self._airborne = False
            rec.log("series/path/touchdown", rr.Scalars(height))
            self.log_event(
                t_s,
                f"touchdown at t = {t_s:.3f} s: {pos[0]:+.2f} m along, {pos[1]:+.2f} m across the aim point, "
                f"pitch {math.degrees(s.pitch_rad):+.1f} deg, roll {math.degrees(s.roll_rad):+.1f} deg",
            )
        if result.outcome is not Outcome.RUNNING and not self._ended:
            self._ended = True
            level = "INFO" if result.outcome is Outcome.LANDED else "WARN"
            self.log_event(t_s, f"episode ended: {result.outcome.value}", level=level)
        if t_s >= self._next_flush:
            self.flush()
            self._next_flush = t_s + FLUSH_S

    def _log_estimate(self, t_s: float, est_deg: tuple[float, float, float], pos_W_m: np.ndarray,
                      sigma_deg: np.ndarray | None) -> None:
        q = self._queue
        q("world/estimate", t_s, rr.Transform3D, translation=pos_W_m,
          mat3x3=euler_to_R(math.radians(est_deg[2]), math.radians(est_deg[1]), math.radians(est_deg[0])))
        truth = self._truth_deg[-1][1]
        for k, axis in enumerate(AXES):
            q(f"series/attitude/{axis}/estimate", t_s, rr.Scalars, scalars=est_deg[k])
            q(f"series/attitude_error/{axis}/estimate", t_s, rr.Scalars, scalars=wrap_deg(est_deg[k] - truth[k]))
            if sigma_deg is not None:
                q(f"series/attitude_error/{axis}/sigma", t_s, rr.Scalars, scalars=(sigma_deg[k], -sigma_deg[k]))

    def _log_vision(self, t_fix: float, fix_deg: tuple[float, float, float]) -> None:
        # the error is against the truth when the image was taken: the newest logged state at or before t_fix
        truth = next((att for t, att in reversed(self._truth_deg) if t <= t_fix + 1e-9), None)
        for k, axis in enumerate(AXES):
            self._queue(f"series/attitude/{axis}/vision", t_fix, rr.Scalars, scalars=fix_deg[k])
            if truth is not None:
                self._queue(f"series/attitude_error/{axis}/vision", t_fix, rr.Scalars,
                            scalars=wrap_deg(fix_deg[k] - truth[k]))

    def log_frame(
        self,
        frame: CameraFrame,
        *,
        detections: Iterable[Any] | None = None,
        reprojected: Iterable[Any] | None = None,
    ) -> None:
        """Log a camera frame: camera pose and pinhole, the image (if rendered,
        and one in ``image_every``), the true marker centres projected into it,
        and the detections.

        A frame already logged (the same object, e.g. by :meth:`log_step`) is
        not logged again; only the detections and reprojections given now are.

        Args:
            frame: a :class:`landsim.sensing.camera_rig.CameraFrame`.
            detections: detected markers, ``(marker_id, uv_px)`` pairs or
                objects with ``marker_id`` and ``uv_px`` (landsim.vision.detect.Detection).
            reprojected: marker centres reprojected with the solver's pose, same form.
        """
        self._check_open()
        if not isinstance(frame, CameraFrame):
            raise ValueError(f"frame must be a landsim.sensing.camera_rig.CameraFrame, got {type(frame).__name__}")
        det_uv, det_ids = _marker_points(detections, "detections")
        rep_uv, rep_ids = _marker_points(reprojected, "reprojected")
        t_s = _finite(frame.t_s, "frame.t_s")
        self._set_time(t_s)
        if frame is not self._last_frame:
            self._last_frame = frame
            self.n_frames += 1
            if self._t_s is None or t_s > self._t_s:
                self._t_s = t_s
            self._log_camera(frame)
        if detections is not None:
            self._queue("world/camera/image/detections", t_s, rr.Points2D, positions=det_uv, labels=det_ids)
            self._queue("series/vision/markers", t_s, rr.Scalars, scalars=float(len(det_ids)))
        if reprojected is not None:
            self._queue("world/camera/image/reprojected", t_s, rr.Points2D, positions=rep_uv, labels=rep_ids)
        if self._t_s is not None:
            self._set_time(self._t_s)

    def _log_camera(self, frame: CameraFrame) -> None:
        rec, k, t_s, q = self._rec, frame.intrinsics, frame.t_s, self._queue
        q("world/camera", t_s, rr.Transform3D, translation=frame.pose.p_W_m, mat3x3=frame.pose.R_WC)
        # the frustum reaches half way to the target
        q("world/camera/image", t_s, rr.Pinhole, image_from_camera=k.K, resolution=(k.width_px, k.height_px),
          image_plane_distance=max(0.5 * frame.slant_range_m, 1.0))
        q("series/camera/focal_mm", t_s, rr.Scalars, scalars=frame.focal_mm)
        q("series/camera/gimbal_deg", t_s, rr.Scalars,
          scalars=(math.degrees(frame.pan_rad), math.degrees(frame.tilt_rad)))
        if frame.image is None:
            if self._image_shown:  # the renderer stopped (out of range, on the ground): blank the view
                rec.log("world/camera/image", rr.EncodedImage.cleared())
                for entity in ("projected", "detections", "reprojected"):
                    self._queue(f"world/camera/image/{entity}", t_s, rr.Points2D, positions=_NO_UV, labels=[])
                self._image_shown = False
            return
        self._rendered += 1
        if (self._rendered - 1) % self.image_every:
            return
        self._log_image(t_s, frame.image)
        self.n_images += 1
        self._image_shown = True
        uv = project_points(self.target.marker_centres_W_m, pose=frame.pose, intrinsics=k)
        ahead = np.all(np.isfinite(uv), axis=1)  # in front of the camera
        q("world/camera/image/projected", t_s, rr.Points2D, positions=uv[ahead],
          labels=[label for label, ok in zip(self._marker_labels, ahead) if ok])

    def _log_image(self, t_s: float, image: np.ndarray) -> None:
        """Hand an image to the encoder thread (started at the first image)."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"frame.image must be an (H, W, 3) uint8 RGB array, got {image.shape} {image.dtype}")
        if self._encoder is None:
            self._encoder = ImageEncoder(self._rec, jpeg_quality=self.jpeg_quality)
        self._encoder.put(t_s, image)

    def log_event(self, t_s: float, text: str, level: str = "INFO") -> None:
        """Log a text event at sim time ``t_s``; WARN, ERROR and CRITICAL events
        also put a fault marker on the height series.

        Raises:
            ValueError: ``level`` not one of :data:`LEVELS`, empty text, bad time.
        """
        self._check_open()
        t_s = _finite(t_s, "t_s")
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"text must be a non-empty string, got {text!r}")
        if level not in LEVELS:
            raise ValueError(f"level = {level!r}: use one of {', '.join(LEVELS)}")
        self._set_time(t_s)
        self._rec.log("events", rr.TextLog(text, level=level))
        if level in _FAULT_LEVELS:
            self._rec.log("series/path/fault", rr.Scalars(self._height_m))
        if self._t_s is not None:
            self._set_time(self._t_s)

    def close(self, summary: dict | None = None) -> Path:
        """Finish the recording: log ``summary`` (the run summary of
        :func:`landsim.io.report.summarise`) as an event and a document, log the
        images still queued, send everything, write the footer and rename the
        file to :attr:`path`. Safe to call twice (the second call does nothing).

        Returns:
            the recording's path.

        Raises:
            ValueError: ``summary`` is not a dict (the recording is still closed).
            RuntimeError: an image could not be logged (the recording is still closed).
        """
        if self._closed:
            return self.path
        error: BaseException | None = None
        if summary is not None and not isinstance(summary, dict):
            error = ValueError(f"summary must be a dict or None, got {type(summary).__name__}")
        elif summary is not None:
            outcome, reason = summary.get("outcome"), summary.get("reason")
            text = "summary: " + (str(outcome).upper() if outcome else "(no outcome)")
            text += f" - {reason}" if reason else ""
            self.log_event(self._t_s or 0.0, text, level="INFO" if outcome == Outcome.LANDED.value else "WARN")
            self._rec.log("summary", rr.TextDocument(_summary_markdown(summary), media_type="text/markdown"),
                          static=True)
        self._closed = True
        atexit.unregister(self._close_at_exit)
        try:
            if self._encoder is not None:
                try:
                    self._encoder.finish()  # logs the images still queued
                except RuntimeError as exc:
                    error = error or exc
            self._send_queued()
            self._rec.flush()
            self._rec.disconnect()  # ends the file sink: writes the footer, closes the file
        finally:
            os.chmod(self._tmp, 0o666 & ~_UMASK)
            os.replace(self._tmp, self.path)
        if error is not None:
            raise error
        return self.path

    @property
    def closed(self) -> bool:
        return self._closed


def _scenario_markdown(sc: Scenario) -> str:
    lines = [f"# Scenario `{sc.name}`", "", sc.description, ""]
    for section, values in sc.to_dict().items():
        if isinstance(values, dict):
            lines += [f"## [{section}]", ""] + [f"- `{k}` = {v!r}" for k, v in values.items()] + [""]
        else:
            lines.append(f"- `{section}` = {values!r}")
    return "\n".join(lines)


def _summary_markdown(summary: dict) -> str:
    import json

    short = {k: v for k, v in summary.items() if k != "scenario_settings"}
    return "# Run summary\n\n```json\n" + json.dumps(short, indent=2) + "\n```\n"


# ------------------------------------------------------------------ viewer


















