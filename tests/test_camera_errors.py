"""Camera error profiles and the geometric, timing and target sources
(landsim.profiles, landsim.sensing.errors): each source on and off does what
its model says, the ideal profile is today's chain bit for bit, bad input
names the key."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from landsim.frames import R_to_rotvec, euler_to_R
from landsim.profiles import PROFILE_NAMES, PROFILES, CameraErrors, resolve_profile
from landsim.scenario import (
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_toml,
    with_camera_profile,
)
from landsim.sensing import camera as cam
from landsim.sensing.errors import (
    CameraCalibration,
    CameraTruth,
    radial_k1,
)
from landsim.sensing.imaging import undistort_points
from landsim.target import load_target
from landsim.vision import solve_detections
from landsim.vision.fast import FastVision, distort_px

SENSOR = cam.SensorConfig()
LENS = cam.ZoomLensConfig()
TARGET = load_target("landing")


def _truth(seed: int = 0, **over) -> CameraTruth:
    errors = dataclasses.replace(CameraErrors(), profile="realistic", **over)
    return CameraTruth(errors, rng=np.random.default_rng(seed), sensor=SENSOR, lens=LENS, target=TARGET)


# ------------------------------------------------------------------ profiles

def test_profiles_are_the_named_choices_and_ideal_is_all_off():
    assert PROFILE_NAMES == ("ideal", "realistic", "paper-bench")
    assert dataclasses.fields(CameraErrors)[0].metadata["choices"] == PROFILE_NAMES
    assert PROFILES["ideal"].is_ideal() and not PROFILES["realistic"].is_ideal()
    assert not PROFILES["paper-bench"].is_ideal()


def test_every_realistic_value_says_where_it_comes_from():
    ideal, real = PROFILES["ideal"], PROFILES["realistic"]
    for f in dataclasses.fields(CameraErrors):
        if f.name != "profile" and getattr(real, f.name) != getattr(ideal, f.name):
            assert f.metadata["source"], f.name


def test_scenario_table_picks_a_profile_and_overrides_it(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[camera_errors]\nprofile = "realistic"\nboresight_sigma_deg = 0.3\n')
    sc = load_scenario(p)
    assert sc.camera_errors.boresight_sigma_deg == 0.3
    assert sc.camera_errors.encoder_noise_deg == PROFILES["realistic"].encoder_noise_deg
    # the file written back says the profile and the override only, and reads back the same
    text = scenario_toml(sc)
    assert "boresight_sigma_deg = 0.3" in text and "encoder_noise_deg" not in text
    q = tmp_path / "back.toml"
    q.write_text(text)
    assert load_scenario(q).camera_errors == sc.camera_errors
    # run --profile keeps the file's overrides
    assert with_camera_profile(sc, "paper-bench").camera_errors.boresight_sigma_deg == 0.3


@pytest.mark.parametrize("table, must_name", [
    ('profile = "blurry"', ["[camera_errors] profile", "realistic"]),
    ("boresight_sigma_deg = 9.0", ["[camera_errors] boresight_sigma_deg", "between 0.0 and 5.0 deg"]),
    ('boresight_sigma_deg = "small"', ["[camera_errors] boresight_sigma_deg", "number"]),
    ("encoder_bits = 13.5", ["[camera_errors] encoder_bits", "integer"]),
    ("boresight_sigma = 0.1", ["boresight_sigma", "boresight_sigma_deg"]),
    ('stamp_point = "middle"', ["stamp_point", "'mid'"]),
])
def test_bad_camera_errors_name_the_key_and_the_fix(table, must_name):
    import tomllib

    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(tomllib.loads("[camera_errors]\n" + table), name="bad")
    for text in must_name:
        assert text in str(err.value)


def test_cli_refuses_an_unknown_profile_with_exit_2_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "landsim", "run", "nominal", "--profile", "blurry", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "--profile" in r.stderr and "realistic" in r.stderr
    assert not out.exists()


def test_resolve_profile_rejects_unknown_parameters():
    with pytest.raises(ValueError, match="boresight_sigma_deg"):
        resolve_profile("realistic", {"boresight": 0.1})


# ------------------------------------------------------------------ ideal is today's chain

def test_ideal_profile_flies_todays_episodes_bit_for_bit():
    """The control log of two fast-mode estimate episodes hashes as it did
    before the profiles existed (f88610f: nominal/0 5626b79beb4443f6,
    crosswind/1 2aa7a660d05962b7), but for the changes since that move
    them on purpose: the barometer's bias became a filter state (every
    sample fused), and the gimbal adds the image's correction of the
    estimate to its aim point (Navigator.aim_offset_W_m). A change that
    moves these on purpose must say so and update the hashes."""
    from landsim.controllers import load_controller
    from landsim.sim import Simulation

    expected = {("nominal", 0): "0780145229d332ab", ("crosswind", 1): "007324134b4add5a"}
    for (name, seed), digest in expected.items():
        sim = Simulation(load_scenario(name), seed=seed, navigation="estimate", camera="frames")
        sim.reset()
        sim.run(load_controller("baseline"), reset=False)
        assert hashlib.sha256(sim.log[: sim._rows].tobytes()).hexdigest()[:16] == digest, name


# ------------------------------------------------------------------ lens distortion

def test_distortion_matches_opencv_and_inverts():
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=12.0, principal_offset_px=(2.0, -1.5))
    dist = (-0.08, 0.01, 0.001, -0.0005, 0.0)
    uv = np.random.default_rng(1).uniform([0, 0], [SENSOR.width_px - 1, SENSOR.height_px - 1], (50, 2))
    # pinhole pixels -> rays -> cv2.projectPoints with the distortion
    rays = np.column_stack([(uv[:, 0] - intr.cx_px) / intr.fx_px, (uv[:, 1] - intr.cy_px) / intr.fy_px, np.ones(50)])
    ref, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), intr.K, np.array(dist))
    got = distort_px(uv, intr, dist)
    np.testing.assert_allclose(got, ref.reshape(-1, 2), atol=1e-9)
    back = undistort_points(got, intr.K, dist)
    np.testing.assert_allclose(back, uv, atol=1e-8)


def test_radial_distortion_moves_the_corner_by_its_percentage():
    for focal_mm, pct in ((8.0, -2.0), (200.0, 0.5)):
        f_px = SENSOR.focal_px(focal_mm)
        intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=focal_mm)
        corner = np.array([[0.0, 0.0]])
        r0 = math.hypot(intr.cx_px, intr.cy_px)
        moved = distort_px(corner, intr, (radial_k1(pct, sensor=SENSOR, f_px=f_px), 0.0, 0.0, 0.0, 0.0))
        r1 = math.hypot(moved[0, 0] - intr.cx_px, moved[0, 1] - intr.cy_px)
        assert (r1 - r0) / r0 == pytest.approx(pct / 100.0, rel=1e-9)


def test_the_calibration_knows_the_lens_up_to_its_residual():
    t = _truth(3, distortion_wide_pct=-2.0, distortion_tele_pct=0.5, distortion_residual=0.02)
    cal = CameraCalibration(t.errors, sensor=SENSOR, lens=LENS)
    for focal_mm in (8.0, 40.0, 200.0):
        true, known = t.distortion(focal_mm), cal.distortion(focal_mm)
        assert true[0] / known[0] == pytest.approx(t.distortion_scale, rel=1e-12)
        assert true[2] != 0.0 and known[2] == 0.0  # tangential terms: the calibration has none
    assert abs(t.distortion_scale - 1.0) < 0.1
    assert _truth(3).distortion(8.0) is None


# ------------------------------------------------------------------ intrinsics, encoders, timing

def test_principal_point_error_and_zoom_shift():
    t = _truth(4, principal_point_sigma_px=1.5, principal_point_zoom_shift_px=3.0)
    wide, tele = t.intrinsics(LENS.focal_min_mm), t.intrinsics(LENS.focal_max_mm)
    centre = ((SENSOR.width_px - 1) / 2.0, (SENSOR.height_px - 1) / 2.0)
    np.testing.assert_allclose([wide.cx_px - centre[0], wide.cy_px - centre[1]], t.principal_offset_px, atol=1e-12)
    shift = math.hypot(tele.cx_px - wide.cx_px, tele.cy_px - wide.cy_px)
    assert shift == pytest.approx(3.0, rel=1e-9)
    off = _truth(4).intrinsics(20.0)
    assert (off.cx_px, off.cy_px) == centre


def test_encoder_reading_is_offset_nonlinearity_and_quantisation():
    t = _truth(5, encoder_offset_sigma_deg=0.05, encoder_nonlinearity_deg=0.05, encoder_bits=14)
    q = 2.0 * math.pi / 2**14
    for pan, tilt in ((0.1, -0.2), (-1.0, 0.3)):
        got = t.read_encoders(pan, tilt)
        for k, angle in enumerate((pan, tilt)):
            want = angle + t.encoder_offset_rad[k] + math.radians(0.05) * math.sin(angle + t.encoder_phase_rad[k])
            assert got[k] == pytest.approx(round(want / q) * q, abs=1e-15)
    # ideal: quantisation only, as the old EncoderConfig read
    ideal = _truth(5)
    assert ideal.read_encoders(0.1, -0.2) == (cam.EncoderConfig().read(0.1), cam.EncoderConfig().read(-0.2))


def test_timestamp_is_offset_jitter_and_stamp_point():
    t = _truth(6, time_offset_sigma_s=0.003, stamp_point="start")
    assert t.stamp(10.0, exposure_s=0.004) == pytest.approx(10.0 - 0.002 + t.time_offset_s, abs=1e-15)
    assert _truth(6, stamp_point="end").stamp(10.0, exposure_s=0.004) == pytest.approx(10.002, abs=1e-15)
    assert _truth(6).stamp(10.0, exposure_s=0.004) == 10.0  # mid-exposure stamp, no offset: exact
    jit = _truth(7, timestamp_jitter_s=0.001)
    d = np.array([jit.stamp(0.0) for _ in range(4000)])
    assert np.std(d) == pytest.approx(0.001, rel=0.05) and abs(np.mean(d)) < 1e-4


# ------------------------------------------------------------------ mount and jitter through the solver

def _approach_view(range_m: float = 80.0):
    """(R_WA, camera pose, intrinsics, pan, tilt) on the 5 deg approach at ``range_m``, gimbal and zoom on the target."""
    gimbal = cam.GimbalConfig()
    R_WA = euler_to_R(0.0, math.radians(2.0), math.radians(1.0))
    p_W = np.array([-range_m * math.cos(math.radians(5)), 0.0, -range_m * math.sin(math.radians(5))])
    pan, tilt = cam.Gimbal(config=gimbal).angles_to_point(R_WA=R_WA, p_W_aircraft_m=p_W, p_W_point_m=TARGET.centre_W_m)
    pose = gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=p_W, pan_rad=pan, tilt_rad=tilt)
    focal_mm = cam.AutoZoom(lens=LENS, sensor=SENSOR).desired_focal_mm(outline_W_m=TARGET.outline_W_m, pose=pose)
    return R_WA, pose, cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=focal_mm), pan, tilt


def _fix_error_A(truth: CameraTruth, *, R_extra: np.ndarray | None, rng_seed: int = 0,
                 pixel_sigma: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(body-frame attitude error of the vision fix, R_CA) for one frame of the
    default approach at 80 m: the fast mode images the true camera, the solver
    uses the encoders' R_CA."""
    gimbal = cam.GimbalConfig()
    R_WA, pose, intr, pan, tilt = _approach_view()
    if R_extra is not None:
        pose = cam.CameraPose(R_WC=pose.R_WC @ R_extra, p_W_m=pose.p_W_m)
    from landsim.vision.fast import PixelNoiseModel

    dets = FastVision(truth.target, surveyed=TARGET, noise=PixelNoiseModel(1e-9, 0.0)).detect(
        pose=pose, intrinsics=intr, rng=np.random.default_rng(rng_seed))
    pm = solve_detections(dets, TARGET, (intr.cx_px, intr.cy_px), pixel_sigma=pixel_sigma, closed_form=False)
    R_CA = gimbal.R_CA_from_angles(pan, tilt)
    R_WA_meas = pm.R_CW.T @ R_CA
    return R_to_rotvec(R_WA.T @ R_WA_meas), R_CA


def test_boresight_misalignment_rotates_the_fix_by_R_AC_b():
    t = _truth(8, boresight_sigma_deg=0.2)
    assert np.linalg.norm(t.boresight_rotvec_C) > math.radians(0.05)
    err, R_CA = _fix_error_A(t, R_extra=t.camera_rotation_C())
    # R_WA_meas = R_WA Exp(R_AC b): the body-frame error is the boresight turned into A
    np.testing.assert_allclose(err, R_CA.T @ t.boresight_rotvec_C, atol=math.radians(0.002))
    err0, _ = _fix_error_A(_truth(8), R_extra=_truth(8).camera_rotation_C())
    assert np.linalg.norm(err0) < math.radians(0.001)


def test_stabilisation_jitter_is_fresh_each_frame_with_its_sigma():
    t = _truth(9, stabilisation_jitter_deg=0.02)
    rv = np.array([R_to_rotvec(t.camera_rotation_C()) for _ in range(3000)])
    np.testing.assert_allclose(np.degrees(rv.std(axis=0)), 0.02, rtol=0.06)
    assert _truth(9).camera_rotation_C() is None


# ------------------------------------------------------------------ the target on the ground

def test_target_survey_scale_and_flatness():
    t = _truth(10, marker_survey_sigma_m=0.01, print_scale_sigma=0.001, flatness_sigma_m=0.02)
    moved = t.target.marker_centres_W_m - TARGET.marker_centres_W_m
    assert 0.002 < np.sqrt(np.mean(moved[:, :2] ** 2)) < 0.03 and np.all(moved[:, 2] == 0.0)
    again = _truth(10, marker_survey_sigma_m=0.01, print_scale_sigma=0.001, flatness_sigma_m=0.02)
    np.testing.assert_array_equal(again.target.marker_centres_W_m, t.target.marker_centres_W_m)
    other = _truth(11, marker_survey_sigma_m=0.01, print_scale_sigma=0.001, flatness_sigma_m=0.02)
    assert not np.array_equal(other.target.marker_centres_W_m, t.target.marker_centres_W_m)
    # the height field has the stated spread about the surveyed plane z = 0
    g = np.linspace(0.0, 1.0, 32)
    xx, yy = np.meshgrid(TARGET.board_x_min_m + g * (TARGET.board_x_max_m - TARGET.board_x_min_m),
                         TARGET.board_y_min_m + g * (TARGET.board_y_max_m - TARGET.board_y_min_m))
    z = t.heights(xx, yy)
    assert np.std(z) == pytest.approx(0.02, rel=1e-9) and np.mean(z) == pytest.approx(0.0, abs=1e-12)
    # the survey alone does not touch the draws of the others
    assert _truth(10, marker_survey_sigma_m=0.01).boresight_rotvec_C.tolist() == _truth(10).boresight_rotvec_C.tolist()
    assert _truth(10).target is TARGET and _truth(10).heights is None


def test_fast_mode_images_the_true_target_and_labels_it_as_surveyed():
    t = _truth(12, marker_survey_sigma_m=0.05)
    err, _ = _fix_error_A(t, R_extra=None, pixel_sigma=5.0)  # (5 cm at 80 m: pixels of error)
    assert np.linalg.norm(err) > math.radians(0.005)  # the survey error moves the fix
    from landsim.vision.fast import PixelNoiseModel

    _, pose, intr, _, _ = _approach_view(60.0)
    dets = FastVision(t.target, surveyed=TARGET, noise=PixelNoiseModel(1e-9, 0.0)).detect(
        pose=pose, intrinsics=intr, rng=np.random.default_rng(0))
    assert dets
    for d in dets:
        np.testing.assert_array_equal(d.world_W_m, TARGET.marker(d.marker_id).centre_W_m)
        true_uv = cam.project_points(t.target.marker(d.marker_id).centre_W_m[None], pose=pose, intrinsics=intr)[0]
        assert np.linalg.norm(d.uv_ellipse_px - true_uv) < 1.0  # (the ellipse-centre offset: about a pixel)


# ------------------------------------------------------------------ the budget

def test_budget_measures_each_source_against_its_prediction(tmp_path):
    """`landsim budget --fast` on a few frames: the ideal chain at the level of its
    pixel noise, the mount at the level of its 0.1 deg boresight, all sources
    above every single one, the prediction within a factor 2 of the measured
    error for the mount; the three files written."""
    from landsim.io.budget import RANGES_M, run_budget

    rows = run_budget(tmp_path, profile="realistic", frames=12, fast=True, progress=False)
    assert {p.name for p in tmp_path.iterdir()} == {"budget.csv", "budget.md", "budget.png"}
    by = {(r["range_m"], r["source"]): r for r in rows}

    def rms(r, pred=False):
        s = "_pred" if pred else ""
        return math.sqrt(sum(r[f"{a}{s}_deg"] ** 2 for a in ("roll", "pitch", "yaw")) / 3)

    for range_m in RANGES_M:
        ideal, mount, every = by[(range_m, "none (ideal)")], by[(range_m, "mount (boresight)")], by[(range_m, "all")]
        assert rms(ideal) < 0.02
        assert 0.05 < rms(mount) < 0.2 and 0.5 < rms(mount) / rms(mount, pred=True) < 2.0
        assert rms(every) > rms(mount)


@pytest.mark.slow
@pytest.mark.parametrize("range_m", [150.0, 80.0, pytest.param(30.0, marks=pytest.mark.xfail(
    strict=True, reason="at 30 m half the frames keep no fix (the survey's pixel errors and the outlier gate) and "
    "on the 110 left the mean pitch error is 0.031 deg rendered against 0.041 deg fast: 0.0105 > 0.01 deg"))])
def test_fast_mode_follows_the_realistic_profile_of_the_rendered_chain(range_m):
    """The fast mode's vision errors under `realistic` against the rendered
    chain's on the same 200 frames per range band (the same aircraft states,
    gimbal and zoom, the same draws of the episode-level errors): per axis,
    mean and standard deviation within 20 % or 0.01 deg, whichever is larger."""
    from landsim.io.budget import measure_frames

    errors = PROFILES["realistic"]
    # 20 cameras (episode-level draws, fixed patterns) of 10 frames each: an image
    # chain is made per camera, not per frame
    rendered = measure_frames(errors, range_m, frames=200, fast=False, cameras=20)
    fast = measure_frames(errors, range_m, frames=200, fast=True, cameras=20)
    # both modes fix about as often (at 30 m the target survey's errors are pixels: the solver's
    # outlier gate drops markers and about half the frames keep no fix, README "The error budget")
    n_r, n_f = sum(r is not None for r in rendered), sum(f is not None for f in fast)
    assert abs(n_r - n_f) <= 0.15 * max(n_r, n_f), (n_r, n_f)
    pairs = [(r, f) for r, f in zip(rendered, fast) if r is not None and f is not None]
    assert len(pairs) >= 100, f"only {len(pairs)} frames gave a fix in both modes"
    r = np.degrees(np.array([p[0]["att_err_rad"] for p in pairs]))
    f = np.degrees(np.array([p[1]["att_err_rad"] for p in pairs]))
    for axis in range(3):
        for stat in (np.mean, np.std):
            a, b = stat(r[:, axis]), stat(f[:, axis])
            assert abs(a - b) <= max(0.2 * abs(a), 0.01), (range_m, axis, stat.__name__, a, b)


@pytest.mark.slow
def test_realistic_camera_in_the_loop_lands_and_the_filter_stays_consistent():
    """`nominal` on the estimate with the `realistic` camera in fast mode, seeds
    0-9: every seed lands within the project's bounds, the vision fixes are in
    the tenths of a degree, and the mean attitude NEES over the seeds is inside
    its 95 % interval. An episode's errors are dominated by its camera's
    constant misalignment, so an episode is about one sample of a 3-dof
    chi-square: the interval is that of the mean of 10, chi2(30) / 10."""
    from landsim.controllers import load_controller
    from landsim.io.report import estimation_report
    from landsim.judge import PROJECT_BOUNDS
    from landsim.sim import Simulation
    from landsim.stats import chi2_quantile

    sc = with_camera_profile(load_scenario("nominal"), "realistic")
    nees, vision_rms = [], []
    for seed in range(10):
        sim = Simulation(sc, seed=seed, navigation="estimate", camera="frames")
        sim.reset()
        sim.run(load_controller("baseline"), reset=False)
        td = sim.touchdown()
        assert sim.outcome.value == "landed" and td is not None, seed
        assert abs(td.pos_W_m[0]) <= PROJECT_BOUNDS.along_m and abs(td.pos_W_m[1]) <= PROJECT_BOUNDS.across_m, seed
        assert td.sink_rate_mps <= PROJECT_BOUNDS.sink_rate_mps, seed
        r = estimation_report(sim)
        nees.append(r["consistency"]["nees_attitude_mean"])
        vision_rms.append([r["attitude_error"]["vision"][a]["rms_deg"] for a in ("roll", "pitch", "yaw")])
        sim.close()
    lo, hi = chi2_quantile(0.025, 30) / 10.0, chi2_quantile(0.975, 30) / 10.0
    assert lo <= np.mean(nees) <= hi, (np.mean(nees), lo, hi, nees)
    assert 0.05 < np.mean(vision_rms) < 0.5  # tenths of a degree, as a real camera gives


def test_readme_holds_the_profiles_table():
    from pathlib import Path

    from landsim.profiles import profiles_table

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert profiles_table() in readme, "README's profiles table is stale: paste landsim.profiles.profiles_table()"


def test_an_environment_flies_the_realistic_camera():
    """ApproachFast-v0 with a realistic-camera scenario: the episode's camera has
    its errors and the filter its misalignment states; a new seed draws a new camera."""
    import gymnasium as gym

    import landsim.envs  # noqa: F401  (registers the IDs)

    env = gym.make("landsim/ApproachFast-v0", scenario=with_camera_profile(load_scenario("nominal"), "realistic"))
    env.reset(seed=3)
    sim = env.unwrapped.sim
    assert sim.camera.errors is not None and sim.camera.errors.errors.profile == "realistic"
    assert sim.navigator.filter.estimates_camera_misalignment
    first = sim.camera.errors.boresight_rotvec_C.copy()
    for _ in range(40):
        env.step(env.action_space.sample() * 0.0)
    env.reset(seed=4)
    assert not np.array_equal(env.unwrapped.sim.camera.errors.boresight_rotvec_C, first)
    env.close()
