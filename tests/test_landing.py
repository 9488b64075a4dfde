"""The baseline autopilot lands the built-in scenarios (real JSBSim), and runs are reproducible."""

import json
import subprocess
import sys

import pytest

from landsim.controllers import load_controller
from landsim.io.report import summarise
from landsim.scenario import load_scenario
from landsim.state import Outcome
from landsim.sim import Simulation

ALONG_M, ACROSS_M, SINK_MPS = 10.0, 2.0, 1.0  # the project's acceptance bounds


def fly(name, seed):
    sim = Simulation(load_scenario(name), seed=seed)
    sim.run(load_controller("baseline"))
    return sim, summarise(sim, controller="baseline")


@pytest.mark.parametrize("name, seed", [("nominal", 0), ("nominal", 7), ("crosswind", 0), ("crosswind", 3), ("crosswind", 11)])
def test_baseline_lands_within_bounds(name, seed):
    sim, s = fly(name, seed)
    assert s["outcome"] == "landed", s["reason"]
    td = s["touchdown"]
    assert abs(td["along_m"]) <= ALONG_M
    assert abs(td["across_m"]) <= ACROSS_M
    assert 0.0 < td["sink_rate_mps"] <= SINK_MPS
    assert abs(td["roll_deg"]) < 10.0
    assert s["final"]["groundspeed_mps"] < 0.31  # rolled out to a stop


@pytest.mark.parametrize("name", ["turbulent", "offset-start"])
def test_baseline_lands_the_harder_scenarios(name):
    sim, s = fly(name, 0)
    assert s["outcome"] == "landed", s["reason"]
    # the project's bound, not a looser one. Seed 0 measured: turbulent 0.257 m/s
    # (along +1.75 m, across -0.39 m), offset-start 0.289 m/s (+0.65 m, -0.20 m).
    td = s["touchdown"]
    assert 0.0 < td["sink_rate_mps"] <= SINK_MPS
    assert abs(td["along_m"]) <= ALONG_M and abs(td["across_m"]) <= ACROSS_M


def test_turbulence_changes_with_seed_and_not_without():
    a, _ = fly("crosswind", 1)
    b, _ = fly("crosswind", 2)
    la, lb = a.logged(), b.logged()
    n = min(len(la["t_s"]), len(lb["t_s"]), 600)
    assert (la["wind_y_mps"][:n] != lb["wind_y_mps"][:n]).any()


def test_same_seed_same_summary_bit_for_bit(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = subprocess.run(
            [sys.executable, "-m", "landsim", "run", "crosswind", "--seed", "5", "--out", str(out)],
            capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        outs.append((out / "summary.json").read_bytes())
        assert (out / "approach.png").stat().st_size > 10_000
    assert outs[0] == outs[1]
    s = json.loads(outs[0])
    for key in ("outcome", "touchdown", "flight_time_s", "scenario", "seed"):
        assert key in s
    for key in ("along_m", "across_m", "sink_rate_mps", "groundspeed_mps", "pitch_deg", "roll_deg"):
        assert key in s["touchdown"]
    assert s["scenario"] == "crosswind" and s["seed"] == 5


def test_hard_touchdown_is_a_crash():
    # A controller that holds the trim and cuts the motor flies into the ground on its glide path.
    from landsim.world.dynamics import Controls

    class Dive:
        def reset(self, scenario):
            pass

        def act(self, nav):
            return Controls(elevator=0.35, throttle=0.0)

    sim = Simulation(load_scenario("nominal"), seed=0)
    outcome = sim.run(Dive())
    assert outcome is Outcome.CRASHED
    assert "hard touchdown" in sim.reason or "other than the landing gear" in sim.reason


def test_timeout_and_out_of_bounds_outcomes(tmp_path):
    import dataclasses

    from landsim.world.dynamics import Controls

    sc = load_scenario("nominal")
    short = dataclasses.replace(sc, limits=dataclasses.replace(sc.limits, time_s=5.0))
    sim = Simulation(short, seed=0)
    assert sim.run(load_controller("baseline")) is Outcome.TIMEOUT
    assert sim.logged()["t_s"][-1] == pytest.approx(5.0, abs=1e-6)

    class HardRight:
        def reset(self, scenario):
            pass

        def act(self, nav):
            # hold 30 deg of right bank with the motor at climb power
            return Controls(elevator=-0.3, aileron=2.0 * (0.5 - nav.roll_rad) - 0.2 * nav.rate_A_radps[0], throttle=0.6)

    sim = Simulation(sc, seed=0)
    assert sim.run(HardRight()) is Outcome.OUT_OF_BOUNDS
    assert "approach box" in sim.reason


def _high_in_a_tailwind():
    # 20 m above a 5 deg glide path in a 2 m/s tailwind: at idle the X8 (a
    # flying wing, no airbrakes) cannot lose that height before the runway
    import dataclasses

    base = load_scenario("nominal")
    return dataclasses.replace(
        base,
        approach=dataclasses.replace(base.approach, glide_path_deg=5.0, airspeed_mps=16.0, height_offset_m=20.0,
                                     distance_m=600.0),
        wind=dataclasses.replace(base.wind, speed_mps=2.0, from_deg=(base.runway.heading_deg + 180.0) % 360.0),
    )


def test_an_approach_that_is_not_stabilised_goes_around_and_climbs_out():
    sim = Simulation(_high_in_a_tailwind(), seed=0)
    controller = load_controller("baseline")
    assert sim.run(controller) is Outcome.GO_AROUND
    # the gate fired where the glide path crosses the 10 m decision height, 10-13 m high
    assert "off the glide path" in controller.go_around_reason and controller.go_around_reason in sim.reason
    assert sim.touchdown() is None
    log = sim.logged()
    t_declared = sim.go_around_t_s
    assert log["t_s"][-1] == pytest.approx(t_declared + 5.0, abs=0.05)  # GO_AROUND_CLIMB_S flown, then judged
    k = int((log["t_s"] <= t_declared).sum()) - 1
    assert log["height_m"][-1] > log["height_m"][k] + 5.0  # climbing away, over the runway end if need be
    assert (log["throttle"][k + 1:] == 1.0).all()
    s = summarise(sim, controller="baseline")
    assert s["outcome"] == "go-around" and s["touchdown"] is None
    from landsim.judge import PROJECT_BOUNDS

    assert PROJECT_BOUNDS.margin(s["outcome"], s["touchdown"]) == -1.0  # not landed, not a crash
    assert not PROJECT_BOUNDS.contains(s["outcome"], s["touchdown"])


def test_a_stabilised_approach_does_not_go_around():
    # the same start on the glide path lands
    import dataclasses

    sc = _high_in_a_tailwind()
    sc = dataclasses.replace(sc, approach=dataclasses.replace(sc.approach, height_offset_m=0.0))
    sim = Simulation(sc, seed=0)
    controller = load_controller("baseline")
    assert sim.run(controller) is Outcome.LANDED, sim.reason
    assert controller.go_around_reason == "" and sim.go_around_t_s is None
