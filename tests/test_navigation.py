"""The loop closed through the camera: IMU + GNSS + baro + vision fixes -> filter -> autopilot (real JSBSim)."""

import pytest

from landsim.controllers import load_controller
from landsim.io.report import estimation_report, summarise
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


@pytest.mark.parametrize("name, seed", [("nominal", 1), ("crosswind", 2)])
def test_lands_on_the_estimate_in_fast_mode(name, seed):
    sim, s, e = fly(load_scenario(name), seed, "frames")
    assert_landed(s)
    c = e["consistency"]
    lo, hi = c["nees_attitude_95"]
    assert 0.5 * lo < c["nees_attitude_mean"] < 2.0 * hi  # near 3 (3 dof); the interval assumes independent samples


@pytest.mark.parametrize("seed", [1, 2])
def test_first_vision_fixes_are_not_gated(seed):
    """Before the target is in view the height comes from GNSS and the
    barometer, whose bias is not a filter state: the filter must not claim
    to know the height better than that bias, or the first vision fixes
    look like outliers (as they did for these seeds, NIS 34 and 131)."""
    sim = Simulation(load_scenario("nominal"), seed=seed, camera="frames", navigation="estimate")
    sim.run(load_controller("baseline"))
    nav = sim.navigator
    poses = [u for u in nav.filter.updates if u.kind == "pose"]
    assert len(poses) > 150
    assert all(u.accepted and u.reason == "" for u in poses[:10])
    assert poses[0].nis < 15.0  # 6 dof: measured 7.9 and 9.2
    # the height variance the first fix met is of the order of the barometer
    # bias variance (0.25 m^2; measured 0.13, GNSS height pulls it lower),
    # not the 0.005 m^2 of fusing every barometer sample
    bias_var = nav.config.baro.bias_turn_on_sigma_m ** 2
    assert poses[0].innovation_cov[5, 5] >= 0.25 * bias_var
    assert nav.baro_skipped > 100  # ... and once vision holds the height, the barometer is not fused


def _with_faults(tmp_path, text):
    base = load_scenario("nominal")
    p = tmp_path / "faulty.toml"
    p.write_text(f'description = "faults"\n[runway]\nheading_deg = {base.runway.heading_deg}\n[approach]\n'
                 f'airspeed_mps = {base.approach.airspeed_mps}\n[faults]\n{text}\n')
    return load_scenario(p)


def test_a_wrong_fix_is_rejected_and_an_outage_bridged(tmp_path):
    sc = _with_faults(tmp_path, "wrong_fix_time_s = 22.0\nwrong_fix_deg = 10.0\ncamera_outage_start_s = 24.0\ncamera_outage_length_s = 2.0")
    sim, s, e = fly(sc, 0, "frames")
    assert_landed(s)
    texts = [ev["text"] for ev in e["events"]]
    assert any("wrong vision fix injected" in t for t in texts)
    assert any("rejected" in t for t in texts)
    times = [f.t_s for f in sim.navigator.fixes]
    assert not any(24.0 <= t < 26.0 for t in times)
    # after the outage the attitude error stays small (<= 0.5 deg, the acceptance bound)
    assert e["attitude_error"]["fused"]["roll"]["max_deg"] <= 0.5


def test_occluded_markers_and_an_imu_bias_step(tmp_path):
    sc = _with_faults(tmp_path, 'occluded_markers = "21,22,23,24,25"\nimu_bias_step_time_s = 20.0\nimu_gyro_bias_step_dps = 0.3')
    sim, s, e = fly(sc, 0, "frames")
    assert_landed(s)
    assert all(f.n_markers <= 10 for f in sim.navigator.fixes)
    assert any("bias step" in ev["text"] for ev in e["events"])
