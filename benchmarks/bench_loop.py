"""Speed of the no-render loop against bare JSBSim stepping, in one process.

Prints simulated seconds per wall second for
  (a) bare JSBSim: the X8 stepped with constant controls, nothing else;
  (b) the landsim loop: Simulation + baseline autopilot on the truth, with
      logging, at the scenario's control rate (and at 120 Hz for comparison);
and their ratio (b / a). Both run the same aircraft, alternately, several times;
the medians are compared, so the machine's drift affects both alike.

    python benchmarks/bench_loop.py [--seconds 30] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

from landsim.controllers import load_controller
from landsim.scenario import load_scenario
from landsim.sim import Simulation


def bare_jsbsim(sim_seconds: float) -> float:
    sim = Simulation(load_scenario("nominal"), seed=0)
    sim.reset()
    fdm = sim.dynamics.fdm
    trim = sim.trim
    fdm["fcs/elevator-cmd-norm"] = trim.elevator
    fdm["fcs/throttle-cmd-norm[0]"] = trim.throttle
    n = int(sim_seconds * 120)
    t0 = time.perf_counter()
    for _ in range(n):
        fdm.run()
    return n / 120 / (time.perf_counter() - t0)


def landsim_loop(sim_seconds: float, control_hz: int | None = None) -> float:
    sc = load_scenario("nominal")
    if control_hz is not None:
        sc = dataclasses.replace(sc, sensors=dataclasses.replace(sc.sensors, control_hz=control_hz))
    sim = Simulation(sc, seed=0)
    ctl = load_controller("baseline")
    result = sim.reset()
    ctl.reset(sc)
    simulated = 0.0
    t0 = time.perf_counter()
    while simulated < sim_seconds:
        t_before = result.truth.t_s
        result = sim.step(ctl.act(result.nav))
        simulated += result.truth.t_s - t_before
        if result.done:
            result = sim.reset()
            ctl.reset(sc)
    return simulated / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    default_hz = load_scenario("nominal").sensors.control_hz
    bare, loop, loop120 = [], [], []
    for _ in range(args.repeats):
        bare.append(bare_jsbsim(args.seconds))
        loop.append(landsim_loop(args.seconds))
        loop120.append(landsim_loop(args.seconds, control_hz=120))
    b, l, l120 = (statistics.median(v) for v in (bare, loop, loop120))
    print(f"bare JSBSim stepping (X8, 120 Hz)           : {b:8.1f} sim s / wall s")
    print(f"landsim loop, controller at {default_hz:3d} Hz (default): {l:8.1f} sim s / wall s")
    print(f"landsim loop, controller at 120 Hz           : {l120:8.1f} sim s / wall s")
    print(f"ratio loop / bare, default                   : {l / b:8.3f}   (goal >= 0.5)")
    print(f"ratio loop / bare, controller at 120 Hz      : {l120 / b:8.3f}")


if __name__ == "__main__":
    main()
