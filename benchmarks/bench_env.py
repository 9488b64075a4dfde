"""Speed of the Gymnasium environments, single and async-vectorised, and the
fast env against bare JSBSim stepping, in one process.

Prints
  (a) env steps per second of each ID with random actions (resets included:
      random actions end an episode within seconds), one env, and
      ``gym.make_vec(ID, num_envs=2, vectorization_mode="async")`` (two worker
      processes on the two cores; steps of both envs counted). Approach-v0
      starts 120 m out (``--render-distance-m``), inside the vision range, so
      that every camera frame (20 Hz) is rendered -- the rendered case;
  (b) whole ``nominal`` episodes flown by the baseline autopilot through the
      env (observation -> action, ``policies/baseline_env.py``): simulated
      seconds per wall second of ApproachFast-v0 next to bare JSBSim stepping
      (``sim.dynamics.fdm.run()`` in a loop, constant controls) and next to
      the core loop with the same autopilot (``Simulation.run``), medians of
      ``--repeats`` alternating runs; and one such episode of Approach-v0.

    python benchmarks/bench_env.py [--steps 4000] [--render-steps 400] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import gymnasium as gym
import numpy as np

import landsim.envs  # noqa: F401  (registers the IDs)
from bench_loop import bare_jsbsim  # the same bare-JSBSim measurement everywhere
from landsim.controllers import load_controller
from landsim.envs import APPROACH_FAST_ID, APPROACH_ID
from landsim.scenario import load_scenario
from landsim.sim import Simulation


def _scenario(env_id: str, render_distance_m: float):
    sc = load_scenario("nominal")
    if env_id == APPROACH_ID:
        sc = dataclasses.replace(sc, approach=dataclasses.replace(sc.approach, distance_m=render_distance_m))
    return sc


def random_single(env_id: str, steps: int, scenario) -> float:
    env = gym.make(env_id, scenario=scenario)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 4)).astype(np.float32)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def random_async(env_id: str, steps: int, scenario, num_envs: int = 2) -> float:
    # Approach-v0: this process has rendered already, and EGL does not survive
    # fork(): its workers start from a fork server.
    vector_kwargs = {"context": "forkserver"} if env_id == APPROACH_ID else {}
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="async", vector_kwargs=vector_kwargs, scenario=scenario)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps // num_envs, num_envs, 4)).astype(np.float32)
    envs.reset(seed=0)
    envs.step(actions[0])  # the workers are up and have rendered once
    t0 = time.perf_counter()
    for a in actions:
        envs.step(a)  # autoreset
    rate = actions.shape[0] * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def core_loop_baseline() -> tuple[float, float]:
    """(simulated s, wall s) of one nominal episode in Simulation.run with the baseline."""
    sim = Simulation(load_scenario("nominal"), seed=0)
    ctl = load_controller("baseline")
    t0 = time.perf_counter()
    sim.run(ctl)
    return sim.dynamics.state.t_s, time.perf_counter() - t0


def env_baseline(env_id: str) -> tuple[float, float, int]:
    """(simulated s, wall s, steps) of one nominal episode through the env with the baseline policy."""
    env = gym.make(env_id)
    policy = load_controller("baseline_env")
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=0)
    policy.reset(env.unwrapped.episode_scenario)
    done, n = False, 0
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        done, n = terminated or truncated, n + 1
    wall = time.perf_counter() - t0
    env.close()
    return info["t_s"], wall, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000, help="env steps per measurement, ApproachFast-v0")
    ap.add_argument("--render-steps", type=int, default=400, help="env steps per measurement, Approach-v0")
    ap.add_argument("--render-distance-m", type=float, default=120.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    print("(a) random actions, env steps per second (resets included)")
    for env_id, steps in ((APPROACH_FAST_ID, args.steps), (APPROACH_ID, args.render_steps)):
        sc = _scenario(env_id, args.render_distance_m)
        single = random_single(env_id, steps, sc)
        vec = random_async(env_id, steps, sc)
        note = f"  [starts {args.render_distance_m:g} m out: renders every camera frame]" if env_id == APPROACH_ID else ""
        print(f"  {env_id:<26} single {single:8.0f}   async x2 {vec:8.0f}   (x{vec / single:.2f}){note}")

    print("(b) nominal episodes, baseline autopilot; simulated seconds per wall second")
    bare, core, fast, steps_per_s = [], [], [], []
    for _ in range(args.repeats):
        bare.append(bare_jsbsim(30.0))
        t_sim, wall = core_loop_baseline()
        core.append(t_sim / wall)
        t_sim, wall, n = env_baseline(APPROACH_FAST_ID)
        fast.append(t_sim / wall)
        steps_per_s.append(n / wall)
    b, c, f = (statistics.median(v) for v in (bare, core, fast))
    print(f"  bare JSBSim stepping (fdm.run, 120 Hz)        : {b:8.1f}")
    print(f"  core loop, Simulation.run + baseline           : {c:8.1f}   ratio to bare {c / b:.3f}")
    print(f"  {APPROACH_FAST_ID} + baseline_env policy : {f:8.1f}   ratio to bare {f / b:.3f}, to core loop {f / c:.3f}"
          f"   ({statistics.median(steps_per_s):.0f} env steps/s)")
    t_sim, wall, n = env_baseline(APPROACH_ID)
    print(f"  {APPROACH_ID} + baseline_env policy     : {t_sim / wall:8.1f}   ({n / wall:.0f} env steps/s; "
          f"one episode, {t_sim:.1f} sim s in {wall:.1f} s, rendering within 150 m)")


if __name__ == "__main__":
    main()
