"""When the loop's sensors sample, which rates it accepts, and which controls it
logs (real JSBSim through landsim.sim.Simulation).

GNSS and barometer are polled once per control step. Each is sampled at the
first poll at or after each of its due times, and the due times are exactly
one sensor period apart -- so the sampling goes on after the touchdown
shortens a control step, and a GNSS rate that does not nest with the control
rate keeps its mean rate. Rates the polls cannot honour are refused.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from landsim.clock import PHYSICS_HZ, step_index
from landsim.controllers import load_controller
from landsim.scenario import ScenarioError, load_scenario
from landsim.sensing.baro import Baro
from landsim.sensing.gnss import Gnss
from landsim.sim import Simulation
from landsim.world.dynamics import Controls


@pytest.fixture
def sample_steps(monkeypatch):
    """Physics-step indices of every GNSS and barometer sample taken (by any code path)."""
    steps = {"gnss": [], "baro": []}
    gnss_sample, baro_sample = Gnss.sample, Baro.sample

    def gnss(self, *, t_s, **kw):
        steps["gnss"].append(step_index(t_s))
        return gnss_sample(self, t_s=t_s, **kw)

    def baro(self, *, t_s, **kw):
        steps["baro"].append(step_index(t_s))
        return baro_sample(self, t_s=t_s, **kw)

    monkeypatch.setattr(Gnss, "sample", gnss)
    monkeypatch.setattr(Baro, "sample", baro)
    return steps


def fly(scenario, seed: int):
    """Fly an estimate episode (fast vision) with the baseline; returns the
    Simulation and the physics-step index of every poll (reset and each control step)."""
    sim = Simulation(scenario, seed=seed, camera="frames", navigation="estimate")
    ctl = load_controller("baseline")
    r = sim.reset()
    polls = [step_index(r.truth.t_s)]
    ctl.reset(scenario)
    while not r.done:
        r = sim.step(ctl.act(r.nav))
        polls.append(step_index(r.truth.t_s))
    sim.close()
    return sim, polls


def expected_steps(polls: list[int], rate_hz: int) -> list[int]:
    """The first poll at or after each due time k * period, for every due time up to the last poll."""
    period = PHYSICS_HZ // rate_hz
    return [next(p for p in polls if p >= due) for due in range(0, polls[-1] + 1, period)]


def _scenario(tmp_path, sensors: str, name: str = "rates"):
    base = load_scenario("nominal")
    p = tmp_path / f"{name}.toml"
    p.write_text(f'description = "sensor rates"\n[runway]\nheading_deg = {base.runway.heading_deg}\n'
                 f'[approach]\nairspeed_mps = {base.approach.airspeed_mps}\n[sensors]\n{sensors}\n')
    return p


def test_gnss_and_baro_keep_sampling_through_touchdown_and_roll_out(sample_steps):
    sc = load_scenario("nominal")
    sim, polls = fly(sc, seed=2)  # measured: the touchdown at physics step 3343, 1 past the control grid
    td = sim.touchdown()
    assert sim.outcome.value == "landed" and td is not None
    td_step = step_index(td.t_s)
    # the touchdown cut its control step short: every later poll is off the 3-step grid of the
    # earlier ones, where the GNSS (24 steps) and baro (6 steps) due times used to fall
    assert td_step % sim.steps_per_control != 0
    assert polls[-1] - td_step >= 2 * PHYSICS_HZ  # a roll-out of 2 s or more
    for sensor, rate_hz in (("gnss", sc.sensors.gnss_hz), ("baro", 20)):
        got = sample_steps[sensor]
        assert got == expected_steps(polls, rate_hz), sensor
        after = [s for s in got if s > td_step]
        assert len(after) >= (polls[-1] - td_step) * rate_hz // PHYSICS_HZ, f"{sensor} samples stopped after touchdown"


def test_a_gnss_rate_that_does_not_nest_with_the_control_rate_keeps_its_mean_rate(tmp_path, sample_steps):
    """24 Hz GNSS polled at 40 Hz: due every 5 physics steps, polled every 3. It
    used to sample only where both grids meet, at 8 Hz."""
    sc = load_scenario(_scenario(tmp_path, "gnss_hz = 24\ncontrol_hz = 40"))
    sim, polls = fly(sc, seed=0)
    got = sample_steps["gnss"]
    assert got == expected_steps(polls, 24)
    duration_s = polls[-1] / PHYSICS_HZ
    assert len(got) == pytest.approx(24 * duration_s, abs=1.0)
    # each fix is taken at most one poll interval (2 physics steps) after it was due
    lateness = [s - k * 5 for k, s in enumerate(got)]
    assert min(lateness) == 0 and max(lateness) == 2


@pytest.mark.parametrize(
    "sensors, key",
    [("gnss_hz = 60\ncontrol_hz = 40", "gnss_hz = 60 is above control_hz = 40"),
     ("gnss_hz = 24\ncontrol_hz = 20\ncamera_hz = 20", "gnss_hz = 24 is above control_hz = 20"),
     ("camera_hz = 60\ncontrol_hz = 40", "camera_hz = 60 is above control_hz = 40")],
)
def test_rates_the_polls_cannot_honour_are_refused(tmp_path, sensors, key):
    path = _scenario(tmp_path, sensors)
    with pytest.raises(ScenarioError, match=key):
        load_scenario(path)
    proc = subprocess.run([sys.executable, "-m", "landsim", "run", str(path), "--camera", "off",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, stdin=subprocess.DEVNULL,
                          timeout=120)
    assert proc.returncode == 2 and key in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_control_rate_below_the_barometer_rate_is_refused_with_the_estimate(tmp_path):
    path = _scenario(tmp_path, "control_hz = 10\ncamera_hz = 10")
    sc = load_scenario(path)  # fine for the truth loop (no barometer)
    with pytest.raises(ValueError, match=r"control_hz = 10 is below the barometer's rate \(20 Hz"):
        Simulation(sc, seed=0, navigation="estimate")
    proc = subprocess.run([sys.executable, "-m", "landsim", "run", str(path), "--estimate", "--camera", "frames",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, stdin=subprocess.DEVNULL,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "control_hz = 10 is below the barometer's rate" in proc.stderr and "use control_hz >= 20" in proc.stderr


def test_the_log_and_the_step_carry_the_controls_as_applied():
    """JSBSim gets the commands clipped to [-1, 1]: the flight log (and so the
    plot) and StepResult.controls show what it got, not what was asked."""
    sim = Simulation(load_scenario("nominal"), seed=0)
    first = sim.reset()
    assert first.controls is None
    r = sim.step(Controls(elevator=-4.0, aileron=0.3, rudder=2.0, throttle=1.7))
    assert r.controls == Controls(elevator=-1.0, aileron=0.3, rudder=1.0, throttle=1.0)
    log = sim.logged()
    assert [log[k][-1] for k in ("elevator", "aileron", "rudder", "throttle")] == [-1.0, 0.3, 1.0, 1.0]
    r = sim.step(Controls(throttle=-3.0))  # idle and full brakes
    assert r.controls.throttle == -1.0 and sim.logged()["throttle"][-1] == -1.0
    # the truth loop has no navigation: nothing delivered, as empty tuples
    assert (r.vision_fixes, r.detections, r.events, r.frame_measured) == ((), (), (), False)
    sim.close()
