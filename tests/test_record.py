"""Rerun recordings of episodes (landsim.io.recorder), end to end: real JSBSim,
the real renderer, the real vision and filter, the real Rerun SDK and CLI.

One rendered ``nominal`` episode is flown and recorded for the module by
``python -m landsim run nominal --estimate --record F.rrd --out D``; its
recording is read back with ``rerun.chunk.RrdReader`` and checked against
``D/summary.json``: the vision series (number of fixes, their times, the
attitude errors' RMS), the detections (marker IDs and centres per frame,
against the true marker centres projected into the same frame) and the
estimate. A second episode is interrupted mid-flight inside a ``with
Recorder(...)`` block and must still give a complete, readable recording
of what its StepResults delivered. The Gymnasium env's recordings carry the
same vision data.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import urllib.request

import numpy as np
import pytest
from rerun.chunk import RrdReader

from landsim.sensing.camera import CameraPose, Intrinsics, sensor_preset
from landsim.sensing.camera_rig import CameraFrame
from landsim.controllers import load_controller
from landsim.frames import R_to_euler, wrap_deg
from landsim.io.scene import AXES, TIMELINE
from landsim.io.recorder import Recorder
from landsim.io.replay import WebViewer, verify
from landsim.nav.navigator import NavigationConfig
from landsim.scenario import load_scenario
from landsim.sim import Simulation
from landsim.target import load_target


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


def by_time(times, values) -> dict[float, object]:
    """Rows keyed by their time rounded to the microsecond (one row per time expected)."""
    out = {round(float(t), 6): v for t, v in zip(times, values)}
    assert len(out) == len(times), "two rows at one time"
    return out


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """``run nominal --estimate --record``: (recording path, summary, output folder)."""
    folder = tmp_path_factory.mktemp("record")
    path, out = folder / "nominal.rrd", folder / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "nominal", "--estimate", "--record", str(path), "--out", str(out)],
        capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=900,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["navigation"] == "estimate (vision: rendered images)" and summary["outcome"] == "landed"
    return path, summary, out


def test_recording_has_the_entity_tree(recorded):
    path, _, _ = recorded
    paths = entity_paths(path)
    expected = {
        "/world", "/world/runway", "/world/runway/markings", "/world/glide_path", "/world/target/board",
        "/world/target/markers", "/world/aircraft", "/world/aircraft/body", "/world/chase", "/world/track",
        "/world/estimate", "/world/estimate/body",
        "/world/camera", "/world/camera/image", "/world/camera/image/detections", "/world/camera/image/projected",
        "/series/path/height", "/series/path/deviation", "/series/path/touchdown", "/series/speed",
        "/series/controls", "/series/camera/focal_mm", "/series/camera/gimbal_deg", "/series/vision/markers",
        "/events", "/scenario", "/summary",
    }
    for axis in AXES:
        expected |= {f"/series/attitude/{axis}/{kind}" for kind in ("truth", "vision", "estimate")}
        expected |= {f"/series/attitude_error/{axis}/{kind}" for kind in ("vision", "estimate", "sigma")}
    assert expected <= paths, f"missing: {sorted(expected - paths)}"
    # one recording and its default blueprint; only the sim timeline
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    assert reader.recordings()[0].application_id == "landsim"
    timelines = {t for chunk in reader.stream() for t in chunk.timeline_names}
    assert timelines == {TIMELINE}


def test_camera_frames_and_images_are_all_logged(recorded):
    path, summary, _ = recorded
    rendered = summary["camera"]["frames_rendered"]
    assert rendered > 150  # the vision phase of the nominal approach (measured 212)
    t_img, images = read_series(path, "world/camera/image", "EncodedImage:blob")
    assert len(images) == rendered
    assert all(bytes(row[0][:2]) == b"\xff\xd8" for row in images[:3])  # one JPEG blob a row
    t_pin, _ = read_series(path, "world/camera/image", "Pinhole:image_from_camera")
    # a frame every 1/camera_hz from the start to the end of the episode
    camera_hz = summary["scenario_settings"]["sensors"]["camera_hz"]
    assert len(t_pin) == math.floor(summary["flight_time_s"] * camera_hz + 1e-6) + 1
    assert set(np.round(t_img, 6)) <= set(np.round(t_pin, 6))


def test_vision_fixes_are_the_summary_s(recorded):
    """Every vision fix of the run is in the recording, at the time its image was
    taken, and their attitude errors are the summary's."""
    path, summary, _ = recorded
    e = summary["estimation"]
    t_vis, _ = read_series(path, "series/attitude/pitch/vision", "Scalars:scalars")
    assert len(t_vis) == e["vision_fixes"] > 150  # measured 191
    assert np.all(np.diff(t_vis) > 0)
    assert t_vis[0] == pytest.approx(e["acquisition"]["first_fix_s"], abs=1e-9)
    t_img, _ = read_series(path, "world/camera/image", "EncodedImage:blob")
    assert set(np.round(t_vis, 6)) <= set(np.round(t_img, 6))  # each from a rendered image
    phase = t_vis >= e["acquisition"]["first_accepted_s"] - 1e-9  # the report's statistics start there
    for axis in AXES:
        t_err, err = read_series(path, f"series/attitude_error/{axis}/vision", "Scalars:scalars")
        assert np.array_equal(t_err, t_vis)
        err = np.array([row[0] for row in err])[phase]
        want = e["attitude_error"]["vision"][axis]
        assert float(np.sqrt(np.mean(err**2))) == pytest.approx(want["rms_deg"], abs=6e-6)  # rounded to 5 places
        assert float(np.abs(err).max()) == pytest.approx(want["max_deg"], abs=6e-6)


def test_detections_are_the_markers_of_each_pose(recorded):
    """Per measured frame, the markers the solver used: real marker IDs (at least
    the solver's minimum), at the true marker centres projected into that frame
    (within 0.25 px), on exactly the frames that gave a vision fix; the frames
    that gave none log zero markers."""
    path, summary, _ = recorded
    e = summary["estimation"]
    marker_ids = {str(i) for i in load_target(summary["scenario_settings"]["runway"]["target"]).marker_ids}
    t_det, labels = read_series(path, "world/camera/image/detections", "Points2D:labels")
    _, positions = read_series(path, "world/camera/image/detections", "Points2D:positions")
    t_vis, _ = read_series(path, "series/attitude/pitch/vision", "Scalars:scalars")
    assert np.array_equal(t_det, t_vis)  # (empty rows -- frames without a pose -- are left out)
    min_markers = NavigationConfig().min_markers
    for ids in labels:
        assert set(ids) <= marker_ids and len(set(ids)) == len(ids) >= min_markers
    t_proj, proj_labels = read_series(path, "world/camera/image/projected", "Points2D:labels")
    _, proj_positions = read_series(path, "world/camera/image/projected", "Points2D:positions")
    projected = by_time(t_proj, [dict(zip(ids, uv)) for ids, uv in zip(proj_labels, proj_positions)])
    worst = 0.0
    for t, ids, uv in zip(t_det, labels, positions):
        true_uv = projected[round(float(t), 6)]
        worst = max(worst, max(math.dist(p, true_uv[i]) for i, p in zip(ids, uv)))
    assert worst < 0.25  # measured 0.11 px
    # the marker count: one per measured frame -- those with a pose and the vision failures (0 markers)
    t_n, n = read_series(path, "series/vision/markers", "Scalars:scalars")
    count = by_time(t_n, [row[0] for row in n])
    assert len(count) == e["vision_fixes"] + e["vision_failures"]
    assert all(count[round(float(t), 6)] == len(ids) for t, ids in zip(t_det, labels))
    assert sum(v == 0.0 for v in count.values()) == e["vision_failures"]


def test_estimate_series_match_the_summary(recorded):
    """The estimate logged at every step; at the fixes' deliveries its attitude
    error is the report's fused error (RMS within 2 %: the report reads the
    filter right after the fix, the NavState after the step's other updates)."""
    path, summary, _ = recorded
    e = summary["estimation"]
    latency = summary["scenario_settings"]["sensors"]["camera_latency_s"]
    t_h, _ = read_series(path, "series/path/height", "Scalars:scalars")
    t_vis, _ = read_series(path, "series/attitude/pitch/vision", "Scalars:scalars")
    delivered = set(np.round(t_vis[t_vis >= e["acquisition"]["first_accepted_s"] - 1e-9] + latency, 6))
    for axis in AXES:
        t_err, err = read_series(path, f"series/attitude_error/{axis}/estimate", "Scalars:scalars")
        assert np.array_equal(t_err, t_h[1:])  # every step but the reset
        err = np.array([row[0] for row in err])
        at = np.array([round(float(t), 6) in delivered for t in t_err])
        assert at.sum() == len(delivered)
        rms = float(np.sqrt(np.mean(err[at] ** 2)))
        assert rms == pytest.approx(e["attitude_error"]["fused"][axis]["rms_deg"], rel=0.02)
        _, sigma = read_series(path, f"series/attitude_error/{axis}/sigma", "Scalars:scalars")
        assert len(sigma) == len(t_err) and all(s[0] == pytest.approx(-s[1]) and s[0] > 0 for s in sigma)


def test_logged_series_match_the_run_summary(recorded):
    path, summary, _ = recorded
    t, height = read_series(path, "series/path/height", "Scalars:scalars")
    control_hz = summary["scenario_settings"]["sensors"]["control_hz"]
    assert len(t) == pytest.approx(summary["flight_time_s"] * control_hz + 1, abs=2)  # one row a step (and the reset)
    assert t[-1] == pytest.approx(summary["flight_time_s"], abs=1e-3)
    assert height[-1][0] == pytest.approx(summary["final"]["height_m"], abs=1e-3)
    assert np.all(np.diff(t) > 0)
    t_td, _ = read_series(path, "series/path/touchdown", "Scalars:scalars")
    assert len(t_td) == 1 and t_td[0] == pytest.approx(summary["touchdown"]["time_s"], abs=1e-3)
    # controls: four values a step, within [-1, 1] (as applied), the reset state has none
    t_c, controls = read_series(path, "series/controls", "Scalars:scalars")
    assert len(t_c) == len(t) - 1 and all(len(row) == 4 and max(map(abs, row)) <= 1.0 for row in controls)
    _, texts = read_series(path, "events", "TextLog:text")
    joined = "\n".join(row[0] for row in texts)
    assert "episode start" in joined and "touchdown at t = " in joined
    assert "episode ended: landed" in joined and "summary: LANDED" in joined
    assert summary["estimation"]["events"] == []  # no faults in nominal: no WARN events, no fault markers
    assert len(read_series(path, "series/path/fault", "Scalars:scalars")[0]) == 0


def test_recording_passes_rerun_rrd_verify(recorded):
    path, _, _ = recorded
    assert "verified without error" in verify(path)
    RrdReader(path).store()  # needs the footer (manifest) written at close
    assert not list(path.parent.glob(f".{path.name}.*")), "no temporary file is left behind"


def test_interrupted_recording_is_readable_to_its_last_step(tmp_path):
    """An estimate episode recorded from its StepResults (fixes, detections, events
    as they came) and stopped as Ctrl-C would stop it, after three rendered images."""
    sc = load_scenario("nominal")
    sim = Simulation(sc, seed=0, camera="render", navigation="estimate")
    path = tmp_path / "interrupted.rrd"
    ctl = load_controller("baseline")
    steps, images = [], 0
    try:
        with pytest.raises(KeyboardInterrupt):
            with Recorder(path, scenario=sc, target=sim.camera.target) as rec:
                r = sim.reset()
                rec.log_reset(r)
                steps.append(r)
                ctl.reset(sc)
                while not r.done:
                    c = ctl.act(r.nav)
                    r = sim.step(c)
                    rec.log_step(r, c, estimate=r.nav)
                    steps.append(r)
                    images += r.frame is not None and r.frame.image is not None
                    if images == 3:
                        raise KeyboardInterrupt  # as Ctrl-C would, mid-episode
    finally:
        sim.close()
    assert rec.closed and path.is_file()
    assert not list(tmp_path.glob(".interrupted.rrd.*"))
    assert "verified without error" in verify(path)
    # everything up to the last step made it into the file: queued series and queued images
    last_t = steps[-1].truth.t_s
    t, height = read_series(path, "series/path/height", "Scalars:scalars")
    assert len(t) == len(steps) and t[-1] == pytest.approx(last_t, abs=1e-9)
    assert height[-1][0] == pytest.approx(steps[-1].truth.height_m, abs=1e-9)
    t_img, _ = read_series(path, "world/camera/image", "EncodedImage:blob")
    assert len(t_img) == 3
    # the estimate's errors and 1-sigma band, in degrees, are the StepResults'
    _, err = read_series(path, "series/attitude_error/roll/estimate", "Scalars:scalars")
    want = [wrap_deg(math.degrees(r.nav.roll_rad - r.truth.roll_rad)) for r in steps[1:]]
    assert [e[0] for e in err] == pytest.approx(want, abs=1e-9)
    _, sigma = read_series(path, "series/attitude_error/yaw/sigma", "Scalars:scalars")
    s_deg = math.degrees(steps[-1].nav.attitude_sigma_rad[2])
    assert sigma[-1] == pytest.approx([s_deg, -s_deg])
    # vision fixes: the ones delivered, at the time their image was taken, errors against the truth of that time
    fixes = [f for r in steps for f in r.vision_fixes]
    assert len(fixes) >= 1  # the first rendered images are in range
    truth = {round(r.truth.t_s, 6): r.truth for r in steps}
    t_vis, _ = read_series(path, "series/attitude/pitch/vision", "Scalars:scalars")
    assert t_vis.tolist() == pytest.approx([f.t_s for f in fixes], abs=1e-9)
    _, roll_err = read_series(path, "series/attitude_error/roll/vision", "Scalars:scalars")
    want = [wrap_deg(math.degrees(R_to_euler(f.R_WA)[2] - truth[round(f.t_s, 6)].roll_rad)) for f in fixes]
    assert [e[0] for e in roll_err] == pytest.approx(want, abs=1e-9)
    # detections: the markers of each measured frame
    t_det, labels = read_series(path, "world/camera/image/detections", "Points2D:labels")
    measured = [r for r in steps if r.frame_measured and r.detections]
    assert t_det.tolist() == pytest.approx([r.frame.t_s for r in measured], abs=1e-9)
    assert labels == [[str(d.marker_id) for d in r.detections] for r in measured]
    # the interruption is an ERROR event with a fault marker at the last step
    t_e, texts = read_series(path, "events", "TextLog:text")
    _, levels = read_series(path, "events", "TextLog:level")
    assert texts[-1] == ["recording interrupted by the user (KeyboardInterrupt)"] and levels[-1] == ["ERROR"]
    assert t_e[-1] == pytest.approx(last_t, abs=1e-9)
    t_f, _ = read_series(path, "series/path/fault", "Scalars:scalars")
    assert t_f.tolist() == pytest.approx([last_t], abs=1e-9)


def test_env_recordings_carry_the_vision_data(tmp_path):
    """ApproachFast-v0 on the estimate, with record_path: the recording has the
    episode's vision fixes and detections (read from its StepResults), as many
    as the episode's evaluator recorded, and a WARN event per navigation event."""
    import gymnasium as gym

    import landsim.envs  # noqa: F401  (registers the environments)

    sc_path = tmp_path / "faulty.toml"
    base = load_scenario("nominal")
    sc_path.write_text(f'description = "one wrong fix"\n[runway]\nheading_deg = {base.runway.heading_deg}\n'
                       f'[approach]\nairspeed_mps = {base.approach.airspeed_mps}\n[faults]\nwrong_fix_time_s = 22.0\n')
    env = gym.make("landsim/ApproachFast-v0", scenario=str(sc_path), record_path=str(tmp_path / "ep.rrd"))
    policy = load_controller("baseline_env")
    obs, info = env.reset(seed=0)
    policy.reset(env.unwrapped.episode_scenario)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
    sim = env.unwrapped.sim
    fixes, events = sim.evaluator.fixes, sim.navigator.events
    env.close()
    path = tmp_path / "ep.rrd"
    assert "verified without error" in verify(path)
    assert len(fixes) > 100
    t_vis, _ = read_series(path, "series/attitude/roll/vision", "Scalars:scalars")
    assert t_vis.tolist() == pytest.approx([f.t_s for f in fixes], abs=1e-9)
    _, roll_err = read_series(path, "series/attitude_error/roll/vision", "Scalars:scalars")
    assert max(abs(e[0]) for e in roll_err) == pytest.approx(10.0, abs=0.1)  # the injected wrong fix
    t_det, labels = read_series(path, "world/camera/image/detections", "Points2D:labels")
    assert len(t_det) == len(fixes) and all(len(ids) >= NavigationConfig().min_markers for ids in labels)
    _, texts = read_series(path, "events", "TextLog:text")
    _, levels = read_series(path, "events", "TextLog:level")
    warned = [t[0] for t, lv in zip(texts, levels) if lv == ["WARN"]]
    assert [ev.text for ev in events] == [w for w in warned if not w.startswith(("episode ended", "summary"))]
    assert len(events) == 2  # the injection and the rejection


def test_web_replay_serves_on_localhost_only(recorded):
    path, _, _ = recorded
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
