"""The navigation through faults, in the closed loop (fast-mode vision, the
baseline on the estimate): the combined case of the envelope-and-faults
issue -- a gyro bias step, then a wrong fix, then a camera outage -- and each
fault of the scenario's [faults] table doing what its schema says, with the
filter never accepting an injected wrong fix."""

import dataclasses
import math

import numpy as np
import pytest

from landsim.controllers import load_controller
from landsim.io.report import estimation_report, summarise
from landsim.judge import PROJECT_BOUNDS
from landsim.scenario import ScenarioError, load_scenario, scenario_from_dict
from landsim.sim import Simulation


def _fly(seed, **faults):
    base = load_scenario("nominal")
    sc = dataclasses.replace(base, faults=dataclasses.replace(base.faults, **faults))
    sim = Simulation(sc, seed=seed, camera="frames", navigation="estimate")
    steps = []
    sim.run(load_controller("baseline"), on_step=lambda r, c: steps.append(r))
    s, e = summarise(sim, controller="baseline"), estimation_report(sim)
    sim.close()
    return sim, s, e, steps


def _within_bounds(s) -> bool:
    return PROJECT_BOUNDS.contains(s["outcome"], s["touchdown"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_combined_case_lands_with_no_wrong_fix_accepted(seed):
    """0.5 deg/s gyro bias step at 20 s (vision phase 17.5-27 s), a 10 deg wrong fix at 22 s, a 2 s camera
    outage at 25 s. Before the gate recovery by bias-jump runs, 4 of 10 seeds of such a case landed: the gate
    rejected every good fix after the step, then reopened on the wrong one."""
    sim, s, e, steps = _fly(seed, imu_bias_step_time_s=20.0, imu_gyro_bias_step_dps=0.5, wrong_fix_time_s=22.0,
                            camera_outage_start_s=25.0, camera_outage_length_s=2.0)
    assert _within_bounds(s), (s["outcome"], s["touchdown"])
    assert e["wrong_fixes"] == {"injected": 1, "accepted": 0}
    # the filter's own record: the one update at the wrong fix's time is a rejection
    (t_wrong,) = sim.navigator.wrong_fix_times
    at_wrong = [u for u in sim.navigator.filter.updates if u.kind == "pose" and u.t_s == t_wrong]
    assert len(at_wrong) == 1 and not at_wrong[0].accepted
    # the bias step is recovered from, by a run of fixes, within half a second (measured: 5 rejected,
    # the 6th fused with the recovery, 0.30 s after the step)
    poses = [u for u in sim.navigator.filter.updates if u.kind == "pose"]
    rec = [u for u in poses if u.reason == "recovery"]
    assert len(rec) == 1 and 20.0 < rec[0].t_s < 20.5
    assert sum(not u.accepted for u in poses if 20.0 <= u.t_s < rec[0].t_s) >= 5  # never a single fix
    # fused attitude within 1 deg of the truth from the first accepted fix on (measured 0.28-0.29 deg)
    assert e["monitor"]["attitude_error_max_vision_deg"] < 1.0
    # and the gyro bias estimate follows the step: within 0.05 deg/s of the truth 2 s after it
    est = sim.navigator.filter.estimate()
    assert np.all(np.abs(np.degrees(est.gyro_bias_A_radps - sim.navigator.imu.gyro_bias_A_radps)) < 0.05)


def test_a_burst_of_identical_wrong_fixes_is_rejected_whole():
    """Twelve wrong fixes in a row (0.6 s), each the truth turned by 10 deg: mutually consistent, but a
    step, not the ramp of a bias jump, and shorter than the 1 s a persistent offset needs: none is accepted."""
    sim, s, e, _ = _fly(0, wrong_fix_time_s=22.0, wrong_fix_count=12)
    assert _within_bounds(s)
    assert e["wrong_fixes"] == {"injected": 12, "accepted": 0}
    assert e["gate"]["pose"]["recoveries"] == 0


def test_an_accelerometer_bias_step_is_recovered_from():
    sim, s, e, _ = _fly(0, accel_bias_step_time_s=20.0, accel_bias_step_mps2=0.5)
    assert _within_bounds(s)
    g = e["gate"]["pose"]
    assert g["recoveries"] >= 1 and g["rejected"] <= 10  # measured 1 and 5 (94 rejected before the fix)
    est = sim.navigator.filter.estimate()
    assert np.all(np.abs(est.accel_bias_A_mps2 - sim.navigator.imu.accel_bias_A_mps2) < 0.15)


def test_gnss_faults_outage_and_jump():
    # an outage of 10 s before the vision phase: no GNSS update in it, and the approach still lands
    sim, s, _, steps = _fly(0, gnss_outage_start_s=8.0, gnss_outage_length_s=10.0)
    assert _within_bounds(s)
    vel = [u.t_s for u in sim.navigator.filter.updates if u.kind == "velocity"]
    assert not any(8.0 <= t < 18.0 for t in vel) and any(t >= 18.0 for t in vel)
    # a 15 m jump across the runway from 20 s, in the vision phase: vision holds the position,
    # the jumped fixes are rejected, the landing is on the centre line
    sim, s, _, _ = _fly(0, gnss_jump_time_s=20.0)
    assert _within_bounds(s) and abs(s["touchdown"]["across_m"]) < 0.5
    pos = [u for u in sim.navigator.filter.updates if u.kind == "position" and 20.5 <= u.t_s <= 26.0]
    assert pos and not any(u.accepted for u in pos)


def test_a_barometer_drift_goes_into_its_bias_state():
    sim, s, _, _ = _fly(0, baro_drift_start_s=5.0, baro_drift_mps=0.1)
    assert _within_bounds(s)
    nav = sim.navigator
    # by touchdown the drift has added ~2 m to the barometer's bias; the filter's bias state took it
    est = nav.filter.estimate()
    true_bias = nav.baro.bias_m + 0.1 * (est.t_s - 5.0)
    assert est.baro_bias_m == pytest.approx(true_bias, abs=0.3)


def test_an_imu_dropout_is_coasted_through():
    sim, s, e, _ = _fly(0, imu_dropout_start_s=22.0, imu_dropout_length_s=0.5)
    assert _within_bounds(s)
    assert any(ev.kind == "imu_dropout" for ev in sim.navigator.events)
    assert e["monitor"]["attitude_error_max_vision_deg"] < 1.0
    # a dropout from the start has nothing to coast on: refused by the scenario, naming the key
    with pytest.raises(ScenarioError, match=r"\[faults\] imu_dropout_start_s = 0.0: .*start it later"):
        scenario_from_dict({"faults": {"imu_dropout_start_s": 0.0}}, name="bad")


def test_a_frozen_camera_delivers_no_fix():
    """The same image again for 1 s: its detections repeat bit for bit, so the frames are refused (a
    real image never repeats with its noise) and no fix is taken from them."""
    sim, s, e, steps = _fly(0, camera_freeze_start_s=22.0, camera_freeze_length_s=1.0)
    assert _within_bounds(s)
    assert e["repeated_frames"] == 20  # 1 s at 20 Hz
    fixes = [f for r in steps for f in r.vision_fixes]
    assert not any(22.0 <= f.t_s < 23.0 for f in fixes) and any(f.t_s >= 23.0 for f in fixes)
    # the same approach without the fault refuses none
    _, _, e0, _ = _fly(0)
    assert e0["repeated_frames"] == 0


def test_the_consistency_monitor_is_in_the_summary():
    _, _, e, _ = _fly(1)
    m = e["monitor"]
    assert m["steps"] > 1000 and 0.95 <= m["within_3_sigma_fraction"] <= 1.0  # measured 0.993
    assert m["attitude_error_max_vision_deg"] < 0.1 < m["attitude_error_max_deg"]  # the initial alignment is 1 deg
    assert math.isfinite(m["normalised_error_max"])
