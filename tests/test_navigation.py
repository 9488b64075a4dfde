"""The loop closed through the camera: IMU + GNSS + baro + vision fixes -> filter -> autopilot (real JSBSim)."""

import numpy as np
import pytest

from landsim.controllers import load_controller
from landsim.frames import R_to_rotvec, euler_to_R
from landsim.io.report import estimation_report, summarise
from landsim.nav.evaluation import chi2_interval, nees
from landsim.scenario import load_scenario
from landsim.sim import Simulation

ALONG_M, ACROSS_M, SINK_MPS = 10.0, 2.0, 1.0


def fly(scenario, seed, camera):
    sim = Simulation(scenario, seed=seed, camera=camera, navigation="estimate")
    sim.run(load_controller("baseline"))
    s = summarise(sim, controller="baseline")
    e = estimation_report(sim)
    sim.close()
    return sim, s, e


def assert_landed(s):
    assert s["outcome"] == "landed", s["reason"]
    td = s["touchdown"]
    assert abs(td["along_m"]) <= ALONG_M and abs(td["across_m"]) <= ACROSS_M and td["sink_rate_mps"] <= SINK_MPS


@pytest.mark.parametrize("seed", [0, 4])
def test_nominal_lands_on_the_estimate_from_rendered_images(seed):
    sim, s, e = fly(load_scenario("nominal"), seed, "render")
    assert_landed(s)
    assert e["vision_fixes_accepted"] >= 150  # 20 Hz from 150 m to touchdown
    fused, vision, dr = (e["attitude_error"][k] for k in ("fused", "vision", "imu_dead_reckoning"))
    for ang in ("roll", "pitch"):
        assert fused[ang]["rms_deg"] <= 0.1
    assert fused["yaw"]["rms_deg"] <= 0.2
    # fusion beats the IMU alone on every angle, and vision alone on at least one
    assert all(fused[a]["rms_deg"] < dr[a]["rms_deg"] for a in ("roll", "pitch", "yaw"))
    assert any(fused[a]["rms_deg"] < vision[a]["rms_deg"] for a in ("roll", "pitch", "yaw"))


class FilterInconsistent(AssertionError):
    """The filter's NEES is outside its chi-square interval (a known defect is xfailed on this type only)."""


def _independent_samples(x) -> int:
    """Independent samples a correlated series holds: n / tau, tau = 1 + 2 sum_k r_k
    (the integrated autocorrelation time, the sum cut where r_k first falls to 0.05)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n, var = x.size, float(x @ x) / x.size
    tau = 1.0
    for k in range(1, n // 3):
        r = float(x[:-k] @ x[k:]) / n / var
        if r <= 0.05:
            break
        tau += 2.0 * r
    return max(1, int(n / tau))


@pytest.mark.parametrize("name, seeds", [
    ("nominal", (1, 2, 3, 4)),
    pytest.param("crosswind", (0, 1, 2, 3), marks=pytest.mark.xfail(
        raises=FilterInconsistent, strict=True,
        reason="the filter is overconfident in attitude in fast mode in turbulence, mostly about body z "
               "(measured: crosswind seeds 0-3 attitude NEES 4.20 / 6.84 / 3.82 / 2.91, pooled 4.43 over 84 "
               "independent samples against 2.50-3.55; turbulent seeds 0-3 pooled 10.2)")),
])
def test_lands_on_the_estimate_in_fast_mode(name, seeds):
    # The attitude NEES (3 dof) averaged over the vision phases of the runs lies
    # in the 95 % chi-square interval of a mean of independent samples.
    # Successive fixes are correlated through the filter (NEES autocorrelation
    # time 3-18 fixes), so the interval is that for the runs' independent
    # samples, not for every fix (the report's nees_attitude_95 is too narrow).
    # Several runs: one run's vision phase holds 8-42 independent samples, too
    # few to tell an inconsistent filter from a run that drew small errors.
    # Measured, nominal seeds 1-4: means 2.25 / 2.39 / 3.88 / 3.78 over
    # 143 / 143 / 141 / 144 fixes, 42 / 22 / 8 / 8 independent; pooled 3.07 over 80: 2.47-3.55.
    pooled, n_independent = [], 0
    for seed in seeds:
        sim, s, e = fly(load_scenario(name), seed, "frames")
        assert_landed(s)
        fixes = sim.evaluator.fixes
        first = next(i for i, f in enumerate(fixes) if f.accepted)
        values = np.array([nees(f.fused_err[:3], f.fused_cov[:3, :3]) for f in fixes[first:]])
        assert values.mean() == pytest.approx(e["consistency"]["nees_attitude_mean"], abs=1e-3)  # the report's figure
        n = _independent_samples(values)
        assert 5 <= n <= values.size // 3
        pooled.append(values)
        n_independent += n
    values = np.concatenate(pooled)
    lo, hi = chi2_interval(3, n_samples=n_independent)
    if not lo <= values.mean() <= hi:
        raise FilterInconsistent(f"{name} seeds {seeds}: attitude NEES {values.mean():.3f} outside {lo:.2f}-{hi:.2f} "
                                 f"({n_independent} independent samples of {values.size})")


@pytest.mark.parametrize("seed", [1, 2])
def test_first_vision_fixes_are_not_gated(seed):
    """Before the target is in view the height comes from GNSS and the
    barometer: the filter must not claim to know the height better than the
    barometer's bias, or the first vision fixes look like outliers (as they
    did for these seeds, NIS 34 and 131, when every barometer sample was
    fused as white noise). The bias is a filter state: once vision holds the
    height, the filter learns it."""
    sim = Simulation(load_scenario("nominal"), seed=seed, camera="frames", navigation="estimate")
    last_fix = {}  # the barometer bias, its estimate and 1-sigma at the last vision fix

    def on_step(result, controls):
        if any(f.accepted for f in result.vision_fixes):
            e = sim.navigator.filter.estimate()
            last_fix.update(true=sim.navigator.baro.bias_m, est=e.baro_bias_m, sigma=e.baro_bias_sigma_m)

    sim.run(load_controller("baseline"), on_step=on_step)
    nav = sim.navigator
    poses = [u for u in nav.filter.updates if u.kind == "pose"]
    assert len(poses) > 125  # measured 143 and 143 (17.5-24.7 s: the view grazes below ~3 m at 45 m out)
    assert all(u.accepted and u.reason == "" for u in poses[:10])
    assert poses[0].nis < 15.0  # 6 dof: measured 7.2 and 8.0
    # the height variance the first fix met is of the order of the barometer
    # bias variance (0.25 m^2; measured 0.13, GNSS height pulls it lower),
    # not the 0.005 m^2 of fusing every barometer sample
    bias_var = nav.config.baro.bias_turn_on_sigma_m ** 2
    assert poses[0].innovation_cov[5, 5] >= 0.25 * bias_var
    # measured: sigma 0.021 m, error 0.010 (seed 1)
    assert last_fix["sigma"] < 0.1 * nav.config.baro.bias_turn_on_sigma_m
    assert abs(last_fix["est"] - last_fix["true"]) < 3.0 * last_fix["sigma"]


def _with_faults(tmp_path, text):
    base = load_scenario("nominal")
    p = tmp_path / "faulty.toml"
    p.write_text(f'description = "faults"\n[runway]\nheading_deg = {base.runway.heading_deg}\n[approach]\n'
                 f'airspeed_mps = {base.approach.airspeed_mps}\n[faults]\n{text}\n')
    return load_scenario(p)


def _fly_steps(scenario, seed, *, on_step=None):
    """:func:`fly` in fast mode, keeping every StepResult; ``on_step(sim, result)`` after each step."""
    sim = Simulation(scenario, seed=seed, camera="frames", navigation="estimate")
    steps = []

    def keep(result, controls):
        steps.append(result)
        if on_step is not None:
            on_step(sim, result)

    sim.run(load_controller("baseline"), on_step=keep)
    s = summarise(sim, controller="baseline")
    e = estimation_report(sim)
    sim.close()
    return sim, s, e, steps


def _attitude_error_A_deg(R_WA, truth) -> np.ndarray:
    """(3,) rotation vector of R_true^T R_WA, deg: the error of ``R_WA`` about the body axes."""
    return np.degrees(R_to_rotvec(euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad).T @ R_WA))


def test_a_wrong_fix_is_rejected_and_an_outage_bridged(tmp_path):
    # the vision phase runs 17.5-24.7 s (measured): the wrong fix and the outage fall inside it
    sc = _with_faults(tmp_path, "wrong_fix_time_s = 20.0\nwrong_fix_deg = 10.0\ncamera_outage_start_s = 21.5\ncamera_outage_length_s = 2.0")
    _, s, e, steps = _fly_steps(sc, 0)
    assert_landed(s)
    period_s, latency_s = 1.0 / sc.sensors.camera_hz, sc.sensors.camera_latency_s
    truth_at = {round(r.truth.t_s, 6): r.truth for r in steps}
    fixes = [f for r in steps for f in r.vision_fixes]
    events = [ev for r in steps for ev in r.events]
    # injected once, into the first frame at or after 20 s (measured: 20.00 s)
    (injected,) = [ev for ev in events if ev.kind == "wrong_fix"]
    assert 20.0 <= injected.t_s < 20.0 + period_s
    # the one rejected fix (of 103 measured) is the injected one, taken at its time and
    # rejected by the gate when it arrived one camera latency later
    (bad,) = [f for f in fixes if not f.accepted]
    assert bad.t_s == injected.t_s and bad.reason == "gate" and bad.nis > 1e4  # measured NIS 1.7e6
    assert bad.t_delivered_s == pytest.approx(bad.t_s + latency_s, abs=1e-9)
    assert [ev.t_s for ev in events if ev.kind == "fix_rejected"] == [bad.t_delivered_s]
    # ... and it carries the fault: the truth turned by 10 deg about body x (measured 10.001; 0.009 on y, z)
    err = _attitude_error_A_deg(bad.R_WA, truth_at[round(bad.t_s, 6)])
    assert err[0] == pytest.approx(10.0, abs=0.05) and np.all(np.abs(err[1:]) < 0.05)
    # every other fix was a good one (measured within 0.02 deg of the truth)
    good = [f for f in fixes if f is not bad]
    assert len(good) > 90 and all(f.accepted for f in good)  # measured 102
    assert max(np.linalg.norm(_attitude_error_A_deg(f.R_WA, truth_at[round(f.t_s, 6)])) for f in good) < 0.1
    # the outage: 2 s of frames (40 at 20 Hz) reach no vision, no fix is taken then, and the vision resumes after it
    in_outage = [r for r in steps if r.frame is not None and 21.5 <= r.frame.t_s < 23.5]
    assert len(in_outage) == round(2.0 / period_s) and not any(r.frame_measured for r in in_outage)
    assert not any(21.5 <= f.t_s < 23.5 for f in fixes)
    assert min(f.t_s for f in fixes if f.t_s >= 21.5) == pytest.approx(23.5, abs=period_s)  # measured 23.50 s
    # after the outage the attitude error stays small (<= 0.5 deg, the acceptance bound)
    assert e["attitude_error"]["fused"]["roll"]["max_deg"] <= 0.5


def test_occluded_markers_and_an_imu_bias_step(tmp_path):
    sc = _with_faults(tmp_path, 'occluded_markers = "21,22,23,24,25"\nimu_bias_step_time_s = 20.0\nimu_gyro_bias_step_dps = 0.3')
    record = []  # (t, estimated, true) gyro bias, rad/s, after every control step

    def on_step(sim, result):
        nv = sim.navigator
        record.append((result.truth.t_s, nv.filter.estimate().gyro_bias_A_radps, nv.imu.gyro_bias_A_radps))

    _, s, _, steps = _fly_steps(sc, 0, on_step=on_step)
    assert_landed(s)
    # Occlusion: the markers each frame's pose was solved from never include an occluded one ...
    occluded = {21, 22, 23, 24, 25}
    used = [{d.marker_id for d in r.detections} for r in steps if r.detections]
    assert len(used) > 100  # frames with a pose (measured 135)
    assert not any(ids & occluded for ids in used)
    assert all(6 <= len(ids) <= 10 for ids in used)  # 15 markers less the 5 (measured 8-10); the solver needs 6
    # ... while the same approach without faults uses them on every frame (measured 179 of 179; all 5 on 170)
    _, _, _, clear = _fly_steps(_with_faults(tmp_path, ""), 0)
    used_clear = [{d.marker_id for d in r.detections} for r in clear if r.detections]
    assert len(used_clear) > 100 and all(ids & occluded for ids in used_clear)
    # Bias step: injected at the first IMU sample at or after 20 s
    (step_event,) = [ev for r in steps for ev in r.events if ev.kind == "imu_bias_step"]
    assert 20.0 <= step_event.t_s < 20.0 + 1.0 / sc.sensors.imu_hz
    t = np.array([r[0] for r in record])
    err_dps = np.degrees(np.array([r[1] - r[2] for r in record]))  # (steps, 3) estimate minus truth
    t_td = s["touchdown"]["time_s"]
    # before the step the estimate holds the turn-on bias (measured within 0.006 deg/s over 19-20 s) ...
    assert np.all(np.abs(err_dps[(t >= 19.0) & (t < 20.0)]) < 0.02)
    # ... the step is 0.3 deg/s on each axis (measured error 0.297-0.304 until the recovery) ...
    (rec,) = [u for u in steps_updates(steps) if u.reason == "recovery"]
    assert 20.2 < rec.t_delivered_s < 20.6  # a run of 5 rejected fixes over 0.25 s, then the bias jump fitted
    assert np.all(np.abs(err_dps[(t > step_event.t_s) & (t < rec.t_delivered_s)]) > 0.25)
    # ... and 0.5 s after the recovery the estimate has followed it, to 10 % of the step on every axis,
    # until the touchdown (measured: within 0.015 deg/s from the recovery on)
    assert np.all(np.abs(err_dps[(t >= rec.t_delivered_s + 0.5) & (t < t_td)]) < 0.03)


def steps_updates(steps):
    """The vision fixes the StepResults delivered, in order."""
    return [f for r in steps for f in r.vision_fixes]


def test_the_navigator_reads_no_truth_but_its_sensor_models_and_the_evaluator_judges_it():
    """The navigator does not import the evaluation; its fusion takes no truth
    (``deliver(t_s)``); an evaluator beside it, owned by the Simulation, keeps
    the per-fix records -- one per vision fix the StepResults delivered, with
    the same fix, verdict and time -- and the IMU-only dead-reckoning twin."""
    import ast
    import inspect
    from pathlib import Path

    import landsim.nav.navigator as navigator_module
    from landsim.nav.navigator import Navigator

    tree = ast.parse(Path(navigator_module.__file__).read_text(encoding="utf-8"))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "landsim.nav.evaluation" not in imported
    assert list(inspect.signature(Navigator.deliver).parameters) == ["self", "t_s"]
    sim, s, e, steps = _fly_steps(load_scenario("nominal"), 2)
    assert_landed(s)
    assert not hasattr(sim.navigator, "fixes") and not hasattr(sim.navigator, "dead_reckoning")
    delivered = [f for r in steps for f in r.vision_fixes]
    records = sim.evaluator.fixes
    assert len(records) == len(delivered) == e["vision_fixes"] > 125  # measured 143
    for rec, fix in zip(records, delivered):
        assert rec.t_s == fix.t_s and rec.accepted == fix.accepted and rec.n_markers == fix.n_markers
        assert np.array_equal(rec.fix.R_WA, fix.R_WA) and np.array_equal(rec.vision_pos_W_m, fix.pos_W_m)
    # each fix came from a frame whose detections were the markers it was solved from
    frames = {round(r.frame.t_s, 6): r for r in steps if r.frame is not None}
    assert all(len(frames[round(f.t_s, 6)].detections) == f.n_markers for f in delivered)
    # the twin started at the first fix and drifted away from the fused estimate on the IMU alone
    assert sim.evaluator.dead_reckoning.initialized
    assert e["attitude_error"]["imu_dead_reckoning"]["yaw"]["rms_deg"] > 10 * e["attitude_error"]["fused"]["yaw"]["rms_deg"]
