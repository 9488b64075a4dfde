"""Fly a controller over many seeds of one or more scenarios and print a table.

    python policies/evaluate.py                       # baseline, nominal + crosswind, 20 seeds
    python policies/evaluate.py --scenarios nominal --seeds 10 --controller path/to/mine.py
    python policies/evaluate.py --controller ppo_approach.zip --compare     # side by side with the baseline
    python policies/evaluate.py --scenarios nominal --seeds 10 --env        # the baseline through the Gymnasium env
    python policies/evaluate.py --scenarios nominal --seeds 10 --estimate --camera render  # on the filter's estimate

A controller is a name in ``policies/``, a ``.py`` file or a saved
Stable-Baselines3 policy ``.zip`` (see ``landsim.controllers``). By default it
flies the core loop directly (``Simulation.run``: NavState -> Controls). With
``--env`` it flies through ``landsim/ApproachFast-v0`` instead, observation ->
action: ``baseline`` (or ``baseline_env``) is the baseline autopilot behind
the observation (``policies/baseline_env.py``), a ``.zip`` is its SB3 model on
the env settings it was trained with; seed N is then ``env.reset(seed=N)``.
``--compare`` also flies the baseline the same way on the same seeds and
prints both side by side (landing rate, touchdown errors, sink rate).

A run counts as a landing within bounds when it ends LANDED with the touchdown
within --along-m of the aim point along the runway, --across-m across it, and a
sink rate of at most --sink-mps (defaults: 10 m, 2 m, 1.0 m/s, the project's
acceptance bounds). Exit status 0 when every run of the evaluated controller
lands within bounds, else 1 (2 for a controller that cannot be loaded).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from landsim.controllers import load_controller
from landsim.judge import PROJECT_BOUNDS, SuccessBounds
from landsim.io.report import summarise
from landsim.scenario import load_scenario
from landsim.sim import Simulation

BASELINE = "baseline"


def _within(s, *, along_m: float, across_m: float, sink_mps: float) -> bool:
    return SuccessBounds(along_m=along_m, across_m=across_m, sink_rate_mps=sink_mps).contains(s["outcome"], s["touchdown"])


class _ModelPolicy:
    """A saved SB3 model as an env policy: observation -> action (deterministic)."""

    def __init__(self, path: str):
        from landsim.envs.sb3 import load_policy_controller, read_env_settings

        self.settings = read_env_settings(path)
        self.model = load_policy_controller(path).model

    def reset(self, scenario) -> None:
        pass

    def __call__(self, obs):
        action, _ = self.model.predict(obs, deterministic=True)
        return action


def _env_policy(spec: str):
    """(policy, env kwargs) for flying ``spec`` through the env."""
    if Path(spec).suffix == ".zip":
        policy = _ModelPolicy(spec)
        return policy, {"action_mode": policy.settings["action_mode"], "observation": policy.settings["observation"]}
    if spec in (BASELINE, "baseline_env"):
        return load_controller("baseline_env"), {}
    raise ValueError(f"--env flies an observation -> action policy: use 'baseline' or a saved .zip, not '{spec}'")


def _fly_env(scenario, seed: int, policy, env_kwargs: dict, spec: str) -> dict:
    import gymnasium as gym

    import landsim.envs  # noqa: F401  (registers the env IDs)
    from landsim.envs import APPROACH_FAST_ID

    env = gym.make(APPROACH_FAST_ID, scenario=scenario, **env_kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        policy.reset(env.unwrapped.episode_scenario)
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            done = terminated or truncated
        s = summarise(env.unwrapped.sim, controller=spec)
        s["episode_seed"], s["seed"] = s["seed"], seed
        return s
    finally:
        env.close()


def evaluate(scenario_name: str, seeds, controller_spec: str, *, along_m: float, across_m: float, sink_mps: float,
             through_env: bool = False, navigation: str = "truth", camera: str = "off"):
    """Fly ``controller_spec`` on ``scenario_name`` for each seed; returns the summaries and pass flags.

    With ``through_env`` the controller flies through ``landsim/ApproachFast-v0`` (observation -> action).
    ``navigation="estimate"`` flies on the filter's estimate (vision fixes from the rendered images
    with ``camera="render"``, else from the fast mode), as ``run --estimate`` does.
    """
    scenario = load_scenario(scenario_name)
    rows = []
    if through_env:
        policy, env_kwargs = _env_policy(controller_spec)
        for seed in seeds:
            s = _fly_env(scenario, seed, policy, env_kwargs, controller_spec)
            rows.append((s, _within(s, along_m=along_m, across_m=across_m, sink_mps=sink_mps)))
        return rows
    controller = load_controller(controller_spec)
    for seed in seeds:
        sim = Simulation(scenario, seed=seed, navigation=navigation, camera=camera)
        sim.run(controller)
        sim.close()
        s = summarise(sim, controller=controller_spec)
        rows.append((s, _within(s, along_m=along_m, across_m=across_m, sink_mps=sink_mps)))
    return rows


def statistics(rows) -> dict:
    """Landing rate, touchdown errors and sink rate of a list of (summary, within) rows."""
    n = len(rows)
    tds = [s["touchdown"] for s, _ in rows if s["touchdown"]]
    out = {
        "runs": n,
        "landed": sum(s["outcome"] == "landed" for s, _ in rows),
        "within": sum(ok for _, ok in rows),
        "touched_down": len(tds),
        "flight_time_mean_s": float(np.mean([s["flight_time_s"] for s, _ in rows])) if rows else float("nan"),
    }
    if tds:
        a = np.array([[t["along_m"], t["across_m"], t["sink_rate_mps"]] for t in tds])
        out.update(
            along_mean_m=float(a[:, 0].mean()),
            along_max_abs_m=float(np.abs(a[:, 0]).max()),
            across_max_abs_m=float(np.abs(a[:, 1]).max()),
            sink_mean_mps=float(a[:, 2].mean()),
            sink_max_mps=float(a[:, 2].max()),
        )
    return out


def _print_runs(name: str, rows) -> None:
    print(f"{'scenario':<13}{'seed':>5}  {'outcome':<13}{'along m':>8}{'across m':>9}{'sink m/s':>9}{'gs m/s':>7}{'pitch':>7}{'roll':>6}  ok")
    for s, ok in rows:
        td = s["touchdown"] or {}
        f = lambda k: f"{td[k]:.2f}" if k in td else "-"  # noqa: E731
        print(f"{name:<13}{s['seed']:>5}  {s['outcome']:<13}{f('along_m'):>8}{f('across_m'):>9}{f('sink_rate_mps'):>9}"
              f"{f('groundspeed_mps'):>7}{f('pitch_deg'):>7}{f('roll_deg'):>6}  {'yes' if ok else 'NO'}")


def _print_comparison(name: str, columns: dict[str, dict]) -> None:
    def cell(st: dict, key: str) -> str:
        n = st["runs"]
        if key == "landed":
            return f"{st['landed']}/{n}"
        if key == "within":
            return f"{st['within']}/{n}"
        if key == "along":
            return f"{st['along_mean_m']:+.2f} ({st['along_max_abs_m']:.2f})" if "along_mean_m" in st else "-"
        if key == "across":
            return f"{st['across_max_abs_m']:.2f}" if "across_max_abs_m" in st else "-"
        if key == "sink":
            return f"{st['sink_mean_mps']:.2f} / {st['sink_max_mps']:.2f}" if "sink_mean_mps" in st else "-"
        return f"{st['flight_time_mean_s']:.1f}"

    labels = [
        ("landed", "landed"),
        ("within", "within bounds"),
        ("along", "touchdown along, mean (max |.|) m"),
        ("across", "touchdown across, max |.| m"),
        ("sink", "sink rate, mean / max m/s"),
        ("time", "flight time, mean s"),
    ]
    width = max(18, *(len(c) + 2 for c in columns))
    print(f"{name}: comparison over {next(iter(columns.values()))['runs']} seeds")
    print(f"  {'':<36}" + "".join(f"{c:>{width}}" for c in columns))
    for key, label in labels:
        print(f"  {label:<36}" + "".join(f"{cell(st, key):>{width}}" for st in columns.values()))
    print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["nominal", "crosswind"])
    ap.add_argument("--seeds", type=int, default=20, help="number of seeds, 0..N-1")
    ap.add_argument("--controller", default=BASELINE, help="name in policies/, .py file or saved policy .zip")
    ap.add_argument("--compare", action="store_true", help="also fly the baseline on the same seeds and compare")
    ap.add_argument("--env", action="store_true", help="fly through landsim/ApproachFast-v0 (observation -> action)")
    ap.add_argument("--estimate", action="store_true", help="fly on the filter's estimate instead of the truth")
    ap.add_argument("--camera", choices=("off", "frames", "render"), default="off",
                    help="with --estimate: render (vision from rendered images) or frames (fast mode, the default)")
    ap.add_argument("--along-m", type=float, default=PROJECT_BOUNDS.along_m)
    ap.add_argument("--across-m", type=float, default=PROJECT_BOUNDS.across_m)
    ap.add_argument("--sink-mps", type=float, default=PROJECT_BOUNDS.sink_rate_mps)
    args = ap.parse_args(argv)
    bounds = dict(along_m=args.along_m, across_m=args.across_m, sink_mps=args.sink_mps)
    nav = dict(navigation="estimate" if args.estimate else "truth", camera=args.camera if args.estimate else "off")
    all_ok = True
    for name in args.scenarios:
        t0 = time.perf_counter()
        try:
            rows = evaluate(name, range(args.seeds), args.controller, through_env=args.env, **bounds, **nav)
        except ValueError as exc:
            print(f"evaluate: error: {exc}", file=sys.stderr)
            return 2
        _print_runs(name, rows)
        st = statistics(rows)
        all_ok &= st["within"] == st["runs"]
        via = " through the env" if args.env else ""
        if st["touched_down"]:
            print(f"{name}: {st['within']}/{st['runs']} within bounds{via}; touchdown along mean {st['along_mean_m']:+.2f} m "
                  f"(max |.| {st['along_max_abs_m']:.2f}), across max |.| {st['across_max_abs_m']:.2f} m, "
                  f"sink mean {st['sink_mean_mps']:.2f} max {st['sink_max_mps']:.2f} m/s  [{time.perf_counter() - t0:.0f} s]\n")
        else:
            print(f"{name}: 0/{st['runs']} touched down{via}\n")
        if args.compare:
            base = statistics(evaluate(name, range(args.seeds), BASELINE, through_env=args.env, **bounds, **nav))
            _print_comparison(name, {Path(args.controller).name: st, BASELINE: base})
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
