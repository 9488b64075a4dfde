"""Rerun recordings of episodes (landsim.io.recorder), end to end: real JSBSim
through landsim.sim.Simulation, the real renderer, the real Rerun SDK and CLI.

One rendered ``nominal`` episode is flown and recorded for the module; its
recording is read back with ``rerun.chunk.RrdReader`` and checked against the
run summary. A second episode is interrupted mid-flight inside a ``with
Recorder(...)`` block and must still give a complete, readable recording.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import urllib.request

import numpy as np
import pytest
from rerun.chunk import RrdReader

from landsim.sensing.camera import CameraPose, Intrinsics, project_points, sensor_preset
from landsim.sensing.camera_rig import CameraFrame
from landsim.controllers import load_controller
from landsim.frames import euler_to_R
from landsim.io.scene import TIMELINE
from landsim.io.recorder import Recorder
from landsim.io.replay import WebViewer, verify
from landsim.io.report import summarise
from landsim.scenario import load_scenario
from landsim.sim import Simulation
from landsim.target import load_target
from landsim.vision.fix import VisionFix


def read_series(path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """Times [s] (sorted) and values of one temporal component of one entity
    (cleared rows -- null or empty -- left out)."""
    times, values = [], []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != f"/{entity}" or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        column = batch.column(component)
        keep = [i for i in range(batch.num_rows) if column[i].is_valid and len(column[i].values)]
        t_ns = batch.column(TIMELINE).to_numpy().astype("timedelta64[ns]").astype(np.int64)
        times += [t_ns[i] / 1e9 for i in keep]
        values += [column[i].as_py() for i in keep]
    order = np.argsort(times, kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def entity_paths(path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(path).stream()}


def fly_recorded(sim: Simulation, rec: Recorder, *, stop_after_images: int | None = None,
                 estimate: bool = False) -> dict:
    """Fly an episode with the baseline autopilot into ``rec``; the true marker
    centres, projected, stand in for the detector's output. Returns counts."""
    sc = sim.scenario
    ctl = load_controller("baseline")
    target = sim.camera.target
    counts = {"steps": 0, "frames": 0, "rendered": 0, "with_detections": 0, "last_t_s": None, "last_height_m": None}

    def count(r) -> None:
        counts["steps"] += 1
        counts["last_t_s"], counts["last_height_m"] = r.truth.t_s, r.truth.height_m
        if r.frame is not None:
            counts["frames"] += 1
            counts["rendered"] += r.frame.image is not None

    r = sim.reset()
    rec.log_reset(r)
    count(r)
    ctl.reset(sc)
    while not r.done:
        c = ctl.act(r.nav)
        before = r.truth
        r = sim.step(c)
        detections = None
        if r.frame is not None and r.frame.image is not None:
            k = r.frame.intrinsics
            uv = project_points(target.marker_centres_W_m, pose=r.frame.pose, intrinsics=k)
            seen = np.all(np.isfinite(uv), axis=1) & np.all((uv >= 0) & (uv < (k.width_px, k.height_px)), axis=1)
            detections = [(i, p) for i, p, ok in zip(target.marker_ids, uv, seen) if ok]
            counts["with_detections"] += bool(detections)
        extra = {}
        if estimate:
            # the estimate is the truth, with the filter's 1-sigma in the NavState; the vision fix
            # is one control step old and 0.01 rad off in roll
            extra = {"estimate": dataclasses.replace(r.nav, attitude_sigma_rad=np.array([0.01, 0.01, 0.02]))}
            if detections is not None:
                extra["vision"] = VisionFix(
                    t_s=before.t_s, R_WA=euler_to_R(before.yaw_rad, before.pitch_rad, before.roll_rad + 0.01),
                    cov_att_A=np.eye(3) * 1e-6, pos_W_m=before.pos_W_m, cov_pos_W=np.eye(3), cov_pose=np.eye(6),
                    f_px=r.frame.intrinsics.fx_px, n_markers=len(detections), rms_px=0.1)
        rec.log_step(r, c, detections=detections, **extra)
        count(r)
        if stop_after_images is not None and counts["rendered"] >= stop_after_images:
            raise KeyboardInterrupt  # as Ctrl-C would, mid-episode
    return counts


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    """A recorded rendered nominal episode: (path, summary, counts)."""
    sc = load_scenario("nominal")
    sim = Simulation(sc, seed=0, camera="render")
    path = tmp_path_factory.mktemp("record") / "nominal.rrd"
    try:
        with Recorder(path, scenario=sc, recording_name="nominal seed 0") as rec:
            counts = fly_recorded(sim, rec)
            assert not path.exists(), "the recording appears under its name only when closed"
            summary = summarise(sim, controller="baseline")
            assert rec.close(summary) == path
    finally:
        sim.close()
    assert rec.closed
    return path, summary, counts


def test_recording_has_the_entity_tree(nominal):
    path, _, _ = nominal
    paths = entity_paths(path)
    expected = {
        "/world", "/world/runway", "/world/runway/markings", "/world/glide_path", "/world/target/board",
        "/world/target/markers", "/world/aircraft", "/world/aircraft/body", "/world/chase", "/world/track",
        "/world/camera", "/world/camera/image", "/world/camera/image/detections", "/world/camera/image/projected",
        "/series/path/height", "/series/path/deviation", "/series/path/touchdown", "/series/speed",
        "/series/controls", "/series/camera/focal_mm", "/series/camera/gimbal_deg", "/series/vision/markers",
        "/series/attitude/roll/truth", "/series/attitude/pitch/truth", "/series/attitude/yaw/truth",
        "/events", "/scenario", "/summary",
    }
    assert expected <= paths, f"missing: {sorted(expected - paths)}"
    # one recording and its default blueprint; only the sim timeline
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    assert reader.recordings()[0].application_id == "landsim"
    timelines = {t for chunk in reader.stream() for t in chunk.timeline_names}
    assert timelines == {TIMELINE}


def test_camera_frames_and_images_are_all_logged(nominal):
    path, summary, counts = nominal
    assert counts["rendered"] > 100  # the vision phase of the nominal approach
    t_img, images = read_series(path, "world/camera/image", "EncodedImage:blob")
    assert len(images) == counts["rendered"]
    assert all(bytes(row[0][:2]) == b"\xff\xd8" for row in images[:3])  # one JPEG blob a row
    t_pin, _ = read_series(path, "world/camera/image", "Pinhole:image_from_camera")
    assert len(t_pin) == counts["frames"]
    assert set(np.round(t_img, 6)) <= set(np.round(t_pin, 6))
    # the stand-in detections: a labelled point per marker in view, at every rendered frame
    t_det, labels = read_series(path, "world/camera/image/detections", "Points2D:labels")
    assert len(t_det) == counts["with_detections"] > 100
    marker_ids = load_target(load_scenario("nominal").runway.target).marker_ids
    assert labels[0] == [str(i) for i in marker_ids]  # the first frame sees every marker
    _, n_markers = read_series(path, "series/vision/markers", "Scalars:scalars")
    assert n_markers[0] == [float(len(marker_ids))]


def test_logged_series_match_the_run_summary(nominal):
    path, summary, counts = nominal
    t, height = read_series(path, "series/path/height", "Scalars:scalars")
    assert len(t) == counts["steps"]
    assert t[-1] == pytest.approx(summary["flight_time_s"], abs=1e-3)
    assert height[-1][0] == pytest.approx(summary["final"]["height_m"], abs=1e-3)
    assert height[-1][0] == pytest.approx(counts["last_height_m"], abs=1e-9)
    assert np.all(np.diff(t) > 0)
    t_td, h_td = read_series(path, "series/path/touchdown", "Scalars:scalars")
    assert summary["outcome"] == "landed"
    assert len(t_td) == 1 and t_td[0] == pytest.approx(summary["touchdown"]["time_s"], abs=1e-3)
    # controls: four values a step, the reset state has none
    t_c, controls = read_series(path, "series/controls", "Scalars:scalars")
    assert len(t_c) == counts["steps"] - 1 and all(len(row) == 4 for row in controls)
    t_e, texts = read_series(path, "events", "TextLog:text")
    joined = "\n".join(row[0] for row in texts)
    assert "episode start" in joined and "touchdown at t = " in joined
    assert "episode ended: landed" in joined and "summary: LANDED" in joined


def test_recording_passes_rerun_rrd_verify(nominal):
    path, _, _ = nominal
    assert "verified without error" in verify(path)
    RrdReader(path).store()  # needs the footer (manifest) written at close
    assert not list(path.parent.glob(f".{path.name}.*")), "no temporary file is left behind"


def test_interrupted_recording_is_readable_to_its_last_step(tmp_path):
    sc = load_scenario("nominal")
    sim = Simulation(sc, seed=0, camera="render")
    path = tmp_path / "interrupted.rrd"
    try:
        with pytest.raises(KeyboardInterrupt):
            with Recorder(path, scenario=sc) as rec:
                fly_recorded(sim, rec, stop_after_images=3, estimate=True)
    finally:
        sim.close()
    assert rec.closed and path.is_file()
    assert not list(tmp_path.glob(".interrupted.rrd.*"))
    assert "verified without error" in verify(path)
    # everything up to the last step made it into the file: queued series and queued images
    last_t = sim.logged()["t_s"][-1]
    t, height = read_series(path, "series/path/height", "Scalars:scalars")
    assert t[-1] == pytest.approx(last_t, abs=1e-9)
    assert height[-1][0] == pytest.approx(sim.logged()["height_m"][-1], abs=1e-9)
    assert len(t) == sim.logged()["t_s"].size
    t_img, _ = read_series(path, "world/camera/image", "EncodedImage:blob")
    assert len(t_img) == 3
    # the estimate equals the truth here, so its errors are zero; the 1-sigma band is logged in degrees
    _, err = read_series(path, "series/attitude_error/roll/estimate", "Scalars:scalars")
    assert len(err) == len(t) - 1 and max(abs(e[0]) for e in err) < 1e-9
    _, sigma = read_series(path, "series/attitude_error/yaw/sigma", "Scalars:scalars")
    assert sigma[-1] == pytest.approx([math.degrees(0.02), -math.degrees(0.02)])
    # vision fixes: logged at the time their image was taken, errors against the truth of that time
    t_vis, _ = read_series(path, "series/attitude/pitch/vision", "Scalars:scalars")
    assert len(t_vis) == 3 and t_vis[-1] == pytest.approx(last_t - 1 / sc.sensors.control_hz, abs=1e-9)
    _, roll_err = read_series(path, "series/attitude_error/roll/vision", "Scalars:scalars")
    _, yaw_err = read_series(path, "series/attitude_error/yaw/vision", "Scalars:scalars")
    assert [e[0] for e in roll_err] == pytest.approx([math.degrees(0.01)] * 3, abs=1e-6)
    assert [e[0] for e in yaw_err] == pytest.approx([0.0] * 3, abs=1e-6)
    # the interruption is an ERROR event with a fault marker at the last step
    t_e, texts = read_series(path, "events", "TextLog:text")
    _, levels = read_series(path, "events", "TextLog:level")
    assert texts[-1] == ["recording interrupted by the user (KeyboardInterrupt)"] and levels[-1] == ["ERROR"]
    assert t_e[-1] == pytest.approx(last_t, abs=1e-9)
    t_f, _ = read_series(path, "series/path/fault", "Scalars:scalars")
    assert t_f.tolist() == pytest.approx([last_t], abs=1e-9)


def test_web_replay_serves_on_localhost_only(nominal):
    path, _, _ = nominal
    with WebViewer(path) as viewer:
        assert viewer.url.startswith(f"http://127.0.0.1:{viewer.port}/?url=rerun%2Bhttp://127.0.0.1:")
        page = urllib.request.urlopen(f"http://127.0.0.1:{viewer.port}/", timeout=10).read()
        assert b"<html" in page.lower()


def test_bad_arguments_are_value_errors(tmp_path):
    sc = load_scenario("nominal")
    with pytest.raises(ValueError, match="must end in .rrd"):
        Recorder(tmp_path / "x.txt", scenario=sc)
    with pytest.raises(ValueError, match="does not exist"):
        Recorder(tmp_path / "missing" / "x.rrd", scenario=sc)
    with pytest.raises(ValueError, match="jpeg_quality"):
        Recorder(tmp_path / "x.rrd", scenario=sc, jpeg_quality=0)
    with pytest.raises(ValueError, match="image_every"):
        Recorder(tmp_path / "x.rrd", scenario=sc, image_every=0)
    with pytest.raises(ValueError, match="scenario"):
        Recorder(tmp_path / "x.rrd", scenario="nominal")
    assert not list(tmp_path.iterdir()), "a rejected recorder leaves no file"
    sensor = sensor_preset("640x480")
    frame = CameraFrame(t_s=0.0, pose=CameraPose(R_WC=np.eye(3), p_W_m=np.zeros(3)),
                        intrinsics=Intrinsics.from_focal_length(sensor=sensor, focal_mm=8.0), focal_mm=8.0,
                        pan_rad=0.0, tilt_rad=0.0, pan_encoder_rad=0.0, tilt_encoder_rad=0.0, slant_range_m=10.0)
    with Recorder(tmp_path / "x.rrd", scenario=sc) as rec:
        with pytest.raises(ValueError, match="level"):
            rec.log_event(0.0, "hello", level="LOUD")
        with pytest.raises(ValueError, match="marker_id"):
            rec.log_frame(frame, detections=[(-1, (1.0, 2.0))])
        with pytest.raises(ValueError, match="uv"):
            rec.log_frame(frame, detections=[(3, (1.0, float("nan")))])
        rec.log_frame(frame, detections=[(3, (1.0, 2.0))])
        assert rec.n_frames == 1
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_event(0.0, "late")
    assert "verified without error" in verify(tmp_path / "x.rrd")


def test_the_core_loop_does_not_import_rerun():
    code = ("import sys, landsim.sim, landsim.io.report, landsim.sensing.camera_rig; "
            "sys.exit(1 if any(m == 'rerun' or m.startswith('rerun.') for m in sys.modules) else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0, "landsim.sim must not import rerun"
