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
    # the project's bound, not a looser one. Seed 0 measured: turbulent 0.615 m/s
    # (along +0.59 m, across +0.18 m), offset-start 0.426 m/s (+0.80 m, -0.99 m).
    # Other turbulent seeds can miss it (README: 18/20, gusts at the flare).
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
