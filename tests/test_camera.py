"""Camera model: projection, intrinsics, gimbal, encoders, auto-zoom, effects."""

import numpy as np
import pytest

from landsim.sensing import camera as cam
from landsim.frames import euler_to_R

SENSOR = cam.SensorConfig()


def _pose_at(p_W, look_at_W, roll_rad=0.0):
    """Camera at p_W looking at look_at_W, image x horizontal, then rolled."""
    z = np.asarray(look_at_W, float) - p_W
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R_WC = np.column_stack([x, np.cross(z, x), z])
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    return cam.CameraPose(R_WC=R_WC @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), p_W_m=p_W)


def test_sensor_presets_keep_the_field_of_view():
    paper = cam.sensor_preset("1292x964")
    assert (paper.width_px, paper.height_px, paper.pixel_pitch_mm) == (1292, 964, 0.00375)
    for name in ("646x482", "640x480"):
        s = cam.sensor_preset(name)
        assert s.width_mm == pytest.approx(paper.width_mm)
        assert s.focal_px(25.0) * paper.width_px / s.width_px == pytest.approx(paper.focal_px(25.0))
    with pytest.raises(ValueError, match="sensor preset"):
        cam.sensor_preset("4k")
    with pytest.raises(ValueError, match="pixel_pitch_mm"):
        cam.SensorConfig(pixel_pitch_mm=0.0)


def test_intrinsics_from_focal_length():
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=35.0, principal_offset_px=(3.0, -2.5))
    assert intr.fx_px == pytest.approx(35.0 / 0.00375)  # 9333.3 px
    assert intr.fy_px == intr.fx_px
    assert (intr.cx_px, intr.cy_px) == (645.5 + 3.0, 481.5 - 2.5)
    K = intr.K
    assert K.shape == (3, 3) and K[2, 2] == 1.0 and K[0, 1] == 0.0
    again = cam.Intrinsics.from_K(K, width_px=1292, height_px=964)
    assert again == intr
    with pytest.raises(ValueError, match="focal_mm"):
        cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=-1.0)
    with pytest.raises(ValueError, match="skew"):
        cam.Intrinsics.from_K(np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]]), width_px=10, height_px=10)


def test_project_points_matches_K():
    rng = np.random.default_rng(1)
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=16.0, principal_offset_px=(4.0, 1.0))
    pose = _pose_at(np.array([-30.0, 2.0, -5.0]), np.zeros(3), roll_rad=0.2)
    p_W = rng.uniform([-5, -5, -1], [5, 5, 0], size=(50, 3))
    uv = cam.project_points(p_W, pose=pose, intrinsics=intr)
    p_C = (pose.R_WC.T @ (p_W - pose.p_W_m).T).T
    h = (intr.K @ p_C.T).T
    np.testing.assert_allclose(uv, h[:, :2] / h[:, 2:], rtol=1e-12)
    # the point on the optical axis lands on the principal point
    on_axis = pose.p_W_m + 10.0 * pose.R_WC[:, 2]
    np.testing.assert_allclose(cam.project_points(on_axis, pose=pose, intrinsics=intr)[0], [intr.cx_px, intr.cy_px])
    behind = pose.p_W_m - pose.R_WC[:, 2]
    assert np.all(np.isnan(cam.project_points(behind, pose=pose, intrinsics=intr)))


def test_camera_pose_validation():
    with pytest.raises(ValueError, match="rotation"):
        cam.CameraPose(R_WC=2 * np.eye(3), p_W_m=np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        cam.CameraPose(R_WC=np.eye(3), p_W_m=np.zeros(2))
    pose = cam.CameraPose(R_WC=np.eye(3), p_W_m=np.zeros(3))
    with pytest.raises(ValueError):
        pose.p_W_m[0] = 1.0  # read-only


def test_R_CA_from_angles():
    e = np.eye(3)
    R0 = cam.R_CA_from_angles(0.0, 0.0)
    np.testing.assert_allclose(R0.T @ e[2], [1, 0, 0], atol=1e-15)  # optical axis = body x
    np.testing.assert_allclose(R0.T @ e[0], [0, 1, 0], atol=1e-15)  # image right = body y
    np.testing.assert_allclose(R0.T @ e[1], [0, 0, 1], atol=1e-15)  # image down = body z
    R_pan = cam.R_CA_from_angles(np.radians(90.0), 0.0)
    np.testing.assert_allclose(R_pan.T @ e[2], [0, 1, 0], atol=1e-15)  # pan right looks right
    tilt = np.radians(-30.0)
    R_tilt = cam.R_CA_from_angles(0.0, tilt)
    np.testing.assert_allclose(R_tilt.T @ e[2], [np.cos(tilt), 0, -np.sin(tilt)], atol=1e-15)  # looks down
    rng = np.random.default_rng(2)
    for pan, t in rng.uniform(-1.5, 1.5, size=(20, 2)):
        R_AM = euler_to_R(*rng.uniform(-0.3, 0.3, size=3))
        R = cam.R_CA_from_angles(pan, t, R_AM=R_AM)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        cfg = cam.GimbalConfig(R_AM=R_AM)
        np.testing.assert_allclose(cfg.R_CA_from_angles(pan, t), R)
        # the camera pose uses the same matrix: R_WC = R_WA R_CA^T
        R_WA = euler_to_R(0.1, -0.05, 0.02)
        pose = cfg.camera_pose(R_WA=R_WA, p_W_aircraft_m=np.zeros(3), pan_rad=pan, tilt_rad=t)
        np.testing.assert_allclose(pose.R_WC.T @ R_WA, R, atol=1e-12)


def test_gimbal_points_at_the_target_within_limits():
    gimbal = cam.Gimbal()
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=50.0)
    R_WA = euler_to_R(np.radians(8.0), np.radians(-2.0), np.radians(12.0))
    p_W = np.array([-120.0, 6.0, -10.5])
    target = np.zeros(3)
    for _ in range(30):
        state = gimbal.step(R_WA=R_WA, p_W_aircraft_m=p_W, p_W_point_m=target, dt_s=0.1)
    pose = gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=p_W)
    np.testing.assert_allclose(pose.p_W_m, p_W + R_WA @ np.array(gimbal.config.mount_position_A_m))
    uv = cam.project_points(target, pose=pose, intrinsics=intr)[0]
    np.testing.assert_allclose(uv, [intr.cx_px, intr.cy_px], atol=1e-6)
    assert state.pan_rate_radps == pytest.approx(0.0, abs=1e-9)
    # a point behind and above the aircraft: both axes end on their limits
    cfg = gimbal.config
    pan, tilt = gimbal.angles_to_point(R_WA=np.eye(3), p_W_aircraft_m=np.zeros(3), p_W_point_m=np.array([-10.0, -0.5, -20.0]))
    assert pan == pytest.approx(cfg.pan_min_rad)
    assert tilt == pytest.approx(cfg.tilt_max_rad)


def test_gimbal_rate_limits():
    cfg = cam.GimbalConfig(max_pan_rate_radps=np.radians(90.0), max_tilt_rate_radps=np.radians(30.0))
    gimbal = cam.Gimbal(config=cfg)
    target = np.array([10.0, 10.0 * np.tan(np.radians(60.0)), 20.0])  # 60 deg right, 45 deg down
    pan_goal, tilt_goal = gimbal.angles_to_point(R_WA=np.eye(3), p_W_aircraft_m=np.zeros(3), p_W_point_m=target)
    history = []
    for _ in range(15):
        s = gimbal.step(R_WA=np.eye(3), p_W_aircraft_m=np.zeros(3), p_W_point_m=target, dt_s=0.05)
        history.append((s.pan_rad, s.tilt_rad))
    history = np.array(history)
    steps = np.abs(np.diff(np.vstack([[0.0, 0.0], history]), axis=0))
    assert steps[:, 0].max() <= np.radians(90.0) * 0.05 + 1e-12
    assert steps[:, 1].max() <= np.radians(30.0) * 0.05 + 1e-12
    assert history[0, 0] == pytest.approx(np.radians(4.5))
    assert history[-1, 0] == pytest.approx(pan_goal)  # 60 deg reached in 0.67 s
    assert history[-1, 1] == pytest.approx(-np.radians(30.0) * 0.75)  # tilt still slewing
    assert tilt_goal < history[-1, 1]
    with pytest.raises(ValueError, match="dt_s"):
        gimbal.step(R_WA=np.eye(3), p_W_aircraft_m=np.zeros(3), p_W_point_m=target, dt_s=-1.0)


def test_encoder_noise_and_quantisation():
    exact = cam.EncoderConfig(noise_std_rad=0.0, resolution_rad=0.0)
    assert exact.read(0.123456) == 0.123456
    quantised = cam.EncoderConfig()
    step = 2 * np.pi / 2**14
    value = quantised.read(0.123456)
    assert abs(value - 0.123456) <= step / 2
    assert value / step == pytest.approx(round(value / step), abs=1e-9)
    noisy = cam.EncoderConfig(noise_std_rad=np.radians(0.05), resolution_rad=0.0)
    rng = np.random.default_rng(3)
    errors = np.array([noisy.read(0.3, rng=rng) - 0.3 for _ in range(4000)])
    assert errors.mean() == pytest.approx(0.0, abs=4 * np.radians(0.05) / np.sqrt(4000))
    assert errors.std() == pytest.approx(np.radians(0.05), rel=0.05)
    # same seed, same readings
    a = [noisy.read(0.3, rng=np.random.default_rng(9)) for _ in range(3)]
    b = [noisy.read(0.3, rng=np.random.default_rng(9)) for _ in range(3)]
    assert a == b
    with pytest.raises(ValueError, match="rng"):
        noisy.read(0.3)
    gimbal = cam.Gimbal(pan_rad=0.2, tilt_rad=-0.1)
    pan, tilt = gimbal.read_encoders(encoder=noisy, rng=np.random.default_rng(4))
    assert abs(pan - 0.2) < 5 * noisy.noise_std_rad and abs(tilt + 0.1) < 5 * noisy.noise_std_rad


def _share(outline, pose, intr):
    uv = cam.project_points(outline, pose=pose, intrinsics=intr)
    return max(np.ptp(uv[:, 0]) / intr.width_px, np.ptp(uv[:, 1]) / intr.height_px)


def test_auto_zoom_keeps_the_target_share():
    lens = cam.ZoomLensConfig()
    zoom = cam.AutoZoom(lens=lens, sensor=SENSOR, config=cam.AutoZoomConfig(frame_share=0.5), focal_mm=lens.focal_min_mm)
    outline = np.array([[-15.5, -4.4, 0], [-15.5, 4.4, 0], [15.5, 4.4, 0], [15.5, -4.4, 0]])
    pose = _pose_at(np.array([-100.0, 0.0, -100.0 * np.tan(np.radians(5.0))]), np.zeros(3))
    # rate-limited: one 0.1 s step zooms by at most exp(0.8 * 0.1)
    f1 = zoom.step(outline_W_m=outline, pose=pose, dt_s=0.1)
    assert f1 == pytest.approx(lens.focal_min_mm * np.exp(0.08))
    for _ in range(60):
        f = zoom.step(outline_W_m=outline, pose=pose, dt_s=0.1)
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=f)
    assert _share(outline, pose, intr) == pytest.approx(0.5, rel=1e-9)
    # far away the lens stops at its long end; too close, at its wide end
    far = _pose_at(np.array([-3000.0, 0.0, -260.0]), np.zeros(3))
    assert zoom.desired_focal_mm(outline_W_m=outline, pose=far) == lens.focal_max_mm
    near = _pose_at(np.array([-10.0, 0.0, -1.0]), np.zeros(3))
    assert zoom.desired_focal_mm(outline_W_m=outline, pose=near) == lens.focal_min_mm
    with pytest.raises(ValueError, match="frame_share"):
        cam.AutoZoomConfig(frame_share=1.5)
    with pytest.raises(ValueError, match="focal_max_mm"):
        cam.ZoomLensConfig(focal_min_mm=50.0, focal_max_mm=20.0)


def test_image_effects():
    img = np.zeros((60, 80), dtype=np.uint8)
    img[30, 40] = 200
    img[10:20, 10:20] = 100
    assert np.array_equal(cam.apply_image_effects(img, config=cam.ImageEffectsConfig()), img)
    bright = cam.apply_image_effects(img, config=cam.ImageEffectsConfig(gain=2.0))
    assert bright[15, 15] == 200 and bright[30, 40] == 255
    flat = np.full((200, 200), 100, dtype=np.uint8)
    noisy = cam.apply_image_effects(
        flat, config=cam.ImageEffectsConfig(read_noise_std_dn=3.0), rng=np.random.default_rng(5)
    )
    assert noisy.astype(float).std() == pytest.approx(3.0, rel=0.05)
    with pytest.raises(ValueError, match="rng"):
        cam.apply_image_effects(flat, config=cam.ImageEffectsConfig(read_noise_std_dn=3.0))
    # motion blur: yaw rate about the camera's y axis streaks along u
    intr = cam.Intrinsics(fx_px=1000.0, fy_px=1000.0, cx_px=40.0, cy_px=30.0, width_px=80, height_px=60)
    point = np.zeros((60, 80), dtype=np.uint8)
    point[30, 40] = 255
    blurred = cam.apply_image_effects(
        point.astype(np.uint8),
        config=cam.ImageEffectsConfig(exposure_s=0.01, gain=20.0),
        angular_rate_C_radps=np.array([0.0, 1.0, 0.0]),  # 1 rad/s -> 10 px streak
        intrinsics=intr,
    )
    cols = np.nonzero(blurred[30])[0]
    assert 9 <= cols.max() - cols.min() <= 12
    assert np.count_nonzero(blurred[:29]) == 0 and np.count_nonzero(blurred[32:]) == 0


def test_camera_angular_rate():
    cfg = cam.GimbalConfig()
    state = cam.GimbalState(pan_rad=0.0, tilt_rad=0.0, pan_rate_radps=0.5, tilt_rate_radps=0.0)
    w_C = cam.camera_angular_rate_C_radps(gimbal=cfg, state=state, rate_A_radps=np.array([0.0, 0.0, 0.1]))
    # body yaw + pan both turn about body z = image down (y_C)
    np.testing.assert_allclose(w_C, [0.0, 0.6, 0.0], atol=1e-15)


@pytest.mark.parametrize("R", [np.diag([1.0, 1.0, -1.0]), 1.001 * np.eye(3), np.full((3, 3), np.nan),
                               np.array([[1.0, 1e-4, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])])
def test_camera_pose_rejects_non_rotations(R):
    with pytest.raises(ValueError, match="rotation matrix|finite"):
        cam.CameraPose(R_WC=R, p_W_m=np.zeros(3))
    # within 1e-6 of orthonormal is accepted
    cam.CameraPose(R_WC=np.array([[1.0, 5e-7, 0.0], [-5e-7, 1.0, 0.0], [0.0, 0.0, 1.0]]), p_W_m=np.zeros(3))


def _fly_to_frame(scenario, *, until):
    """Fly nominal with the baseline on the estimate from rendered images, until
    ``until(sim, result)`` is true for a step with a camera frame; returns (sim, result)."""
    from landsim.controllers import load_controller
    from landsim.sim import Simulation

    sim = Simulation(scenario, seed=0, camera="render", navigation="estimate")
    ctl = load_controller("baseline")
    r = sim.reset()
    ctl.reset(scenario)
    while not r.done:
        r = sim.step(ctl.act(r.nav))
        if r.frame is not None and until(sim, r):
            return sim, r
    sim.close()
    raise AssertionError("the episode ended before the frame")


def test_the_vision_range_is_the_camera_slant_range_for_rendering_and_vision():
    """Near the vision range limit, a frame whose camera is inside the range but
    whose CG is still outside it is rendered and measured (the render decision
    and the navigator's range check use one range, the camera's slant range);
    it used to be left unrendered and counted as a vision failure."""
    import dataclasses

    from landsim.scenario import load_scenario

    sc = load_scenario("nominal")
    frames = []  # (t_s, camera slant range, CG range) of every frame up to the first one in range

    def first_in_range(sim, r):
        frames.append((r.frame.t_s, r.frame.slant_range_m,
                       float(np.linalg.norm(sim.camera.target.centre_W_m - r.truth.pos_W_m))))
        return r.frame.slant_range_m <= sc.sensors.vision_range_m

    sim, _ = _fly_to_frame(sc, until=first_in_range)
    sim.close()
    # the last frame before it: choose a range limit between its camera range and its CG range
    (_, cam_before, _), (t_k, cam_k, cg_k) = frames[-3], frames[-2]
    assert cam_k < cg_k < cam_before  # the camera is ahead of the CG, by less than a frame's flight
    limit = 0.5 * (cam_k + cg_k)
    near = dataclasses.replace(sc, sensors=dataclasses.replace(sc.sensors, vision_range_m=limit))
    # up to that frame nothing depends on the limit: the same flight, and this frame is the first in range
    sim, r = _fly_to_frame(near, until=lambda sim, r: r.frame.t_s >= t_k - 1e-9)
    try:
        assert r.frame.t_s == pytest.approx(t_k, abs=1e-9) and r.frame.slant_range_m == pytest.approx(cam_k, abs=1e-9)
        cg_range = float(np.linalg.norm(sim.camera.target.centre_W_m - r.truth.pos_W_m))
        assert r.frame.slant_range_m <= limit < cg_range
        assert r.frame.image is not None, "the frame inside the vision range was not rendered"
        assert r.frame_measured and len(r.detections) >= 6 and sim.navigator.vision_failures == 0
    finally:
        sim.close()


def _truth_at(t_s, pos_W_m, yaw_deg=0.0, pitch_deg=-3.0, roll_deg=0.0):
    from landsim.world.dynamics import TruthState

    z3 = np.zeros(3)
    return TruthState(t_s=t_s, pos_W_m=np.asarray(pos_W_m, float), vel_W_mps=np.array([14.0, 0.0, 1.2]),
                      yaw_rad=np.radians(yaw_deg), pitch_rad=np.radians(pitch_deg), roll_rad=np.radians(roll_deg),
                      rate_A_radps=z3, airspeed_mps=14.0, alpha_rad=0.0, beta_rad=0.0, specific_force_A_mps2=z3,
                      wind_W_mps=z3, surfaces_rad=np.zeros(2), gear_wow=np.zeros(3, bool), structure_contact=False,
                      on_ground=False)


def _axis_miss_deg(frame, target_W_m):
    """Angle [deg] between the frame's (true) optical axis and the line of sight to ``target_W_m``."""
    d = np.asarray(target_W_m, float) - frame.pose.p_W_m
    axis = frame.pose.R_WC[:, 2]
    return float(np.degrees(np.arccos(np.clip(axis @ d / np.linalg.norm(d), -1.0, 1.0))))


def test_the_rig_points_from_the_pointing_pose_and_renders_from_the_true_pose():
    """Gimbal and zoom follow the pose they are pointed from (the estimate);
    the frame's camera pose is the true one (true gimbal angles on the true airframe)."""
    from landsim.frames import rot_z
    from landsim.sensing.camera_rig import CameraRig, Pointing
    from landsim.target import load_target

    target = load_target("landing")
    truth = _truth_at(0.0, [-100.0, 2.0, -9.0])
    good = Pointing.of(truth)
    bad = Pointing(R_WA=rot_z(np.radians(3.0)) @ good.R_WA, pos_W_m=good.pos_W_m)  # 3 deg yaw error
    rigs = {}
    for name, pointing in (("truth", None), ("good", good), ("bad", bad)):
        rig = CameraRig(target=target, rng=np.random.default_rng(0), render=False)
        rig.reset(truth, pointing=pointing)
        for k in range(1, 21):  # 1 s of frames at 20 Hz, the aircraft held still
            f = rig.frame(_truth_at(0.05 * k, truth.pos_W_m), pointing=pointing)
        rigs[name] = (rig, f)
    assert _axis_miss_deg(rigs["truth"][1], target.centre_W_m) < 1e-6
    assert rigs["good"][1].focal_mm == rigs["truth"][1].focal_mm and rigs["good"][1].pan_rad == rigs["truth"][1].pan_rad
    rig, f = rigs["bad"]
    assert _axis_miss_deg(f, target.centre_W_m) == pytest.approx(3.0, abs=0.05)
    # the frame's pose is the true camera pose at the gimbal's true angles
    R_WA = euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad)
    true_pose = rig.config.gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=truth.pos_W_m, pan_rad=f.pan_rad, tilt_rad=f.tilt_rad)
    np.testing.assert_allclose(f.pose.R_WC, true_pose.R_WC, atol=1e-12)
    np.testing.assert_allclose(f.pose.p_W_m, true_pose.p_W_m, atol=1e-12)
    # searching (the target lost) widens the zoom, by at most search_zoom_out from the framing focal length
    framing = f.focal_mm
    for k in range(21, 61):
        f = rig.frame(_truth_at(0.05 * k, truth.pos_W_m), pointing=bad, search=True)
    assert f.focal_mm == pytest.approx(framing / rig.config.search_zoom_out, rel=1e-9)
    # ... and closes in again once the target is seen
    for k in range(61, 101):
        f = rig.frame(_truth_at(0.05 * k, truth.pos_W_m), pointing=bad)
    assert f.focal_mm == pytest.approx(framing, rel=1e-9)


def test_gimbal_and_zoom_follow_the_estimate_and_re_acquire_the_target_after_a_bad_estimate():
    """A 6 deg yaw error put into the filter at 106 m slant range (overconfident: the
    covariance is kept) turns the gimbal 6 deg off the target at once -- it is
    pointed from the estimate, not the truth -- and the target leaves the frame.
    The zoom widens; within 1 s the target is back in view (a pose from >= 6
    markers), the filter's gate recovery takes the fixes within 2 s, and within
    2.5 s the gimbal is back on the target; the landing is unaffected."""
    import math

    from landsim.controllers import load_controller
    from landsim.frames import rot_z
    from landsim.scenario import load_scenario
    from landsim.sim import Simulation

    sc = load_scenario("nominal")
    sim = Simulation(sc, seed=0, camera="frames", navigation="estimate")
    ctl = load_controller("baseline")
    r = sim.reset()
    ctl.reset(sc)
    t_bad, target = 20.7, sim.camera.target.centre_W_m
    frames = []  # (t_s, axis miss [deg], pose from the frame, a recovery fix delivered)
    while not r.done:
        r = sim.step(ctl.act(r.nav))
        if r.truth.t_s == pytest.approx(t_bad, abs=1e-9):
            f = sim.navigator.filter
            e = f.estimate()
            f.initialize(t_s=e.t_s, R_WA=rot_z(math.radians(6.0)) @ e.R_WA, vel_W_mps=e.vel_W_mps, pos_W_m=e.pos_W_m,
                         gyro_bias_A_radps=e.gyro_bias_A_radps, accel_bias_A_mps2=e.accel_bias_A_mps2, cov=e.cov)
            assert 100.0 < r.frame.slant_range_m < 110.0
        if r.frame is not None and t_bad < r.truth.t_s <= t_bad + 4.0:
            frames.append((r.frame.t_s, _axis_miss_deg(r.frame, target), bool(r.detections),
                           any(v.reason == "recovery" for v in r.vision_fixes)))
    sim.close()
    assert sim.outcome.value == "landed"
    td = sim.touchdown()
    assert abs(td.pos_W_m[0]) < 2.0 and abs(td.pos_W_m[1]) < 0.5
    # pointed from the estimate: 6 deg off the target 0.1 s after the error (the gimbal slews at 90 deg/s)
    assert frames[1][1] == pytest.approx(6.0, abs=0.1)
    lost = [t for t, _, seen, _ in frames if not seen]
    assert lost and lost[0] <= t_bad + 0.1, "the target left the frame"
    back = next(t for t, _, seen, _ in frames if seen and t > lost[0])
    assert back - t_bad <= 1.0
    recovered = next(t for t, _, _, rec in frames if rec)
    assert recovered - t_bad <= 2.0
    on_target = next(t for t, miss, _, _ in frames if t > recovered and miss < 0.1)
    assert on_target - t_bad <= 2.5
    assert all(miss < 0.1 for t, miss, _, _ in frames if t >= on_target)
