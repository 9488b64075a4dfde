"""Fly many episodes of landsim/ApproachFast-v0 with random actions and print a summary.

    python policies/random_episodes.py                    # 1,000 episodes, mild randomisation
    python policies/random_episodes.py --episodes 50 --randomization off

A robustness check of the env: every episode must end (terminated or
truncated) without an exception, with every observation finite and inside the
observation space and every reward finite and equal to the sum of its terms.
Episode seeds are drawn from ``--seed``; actions are uniform in [-1, 1]^4
(``--action-mode`` picks the action meaning). Exit status 1 if any check
fails.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

import numpy as np


def run(episodes: int, *, seed: int, randomization: str, action_mode: str, scenario: str) -> dict:
    """Fly the episodes; returns the counts printed by :func:`main`."""
    import gymnasium as gym

    import landsim.envs  # noqa: F401  (registers the env IDs)
    from landsim.envs import APPROACH_FAST_ID, Randomization

    rand = Randomization.mild() if randomization == "mild" else Randomization()
    env = gym.make(APPROACH_FAST_ID, scenario=scenario, randomization=rand, action_mode=action_mode)
    rng = np.random.default_rng(seed)
    seeds = rng.integers(0, 2**31 - 1, size=episodes)
    outcomes, reasons = Counter(), Counter()
    lengths, returns, sim_s = [], [], []
    bad = {"non_finite_obs": 0, "obs_outside_space": 0, "non_finite_reward": 0, "reward_not_sum": 0, "exceptions": 0}
    errors = []
    t0 = time.perf_counter()
    for ep_seed in seeds:
        try:
            obs, info = env.reset(seed=int(ep_seed))
            done, n, total = False, 0, 0.0
            while not done:
                if not np.all(np.isfinite(obs)):
                    bad["non_finite_obs"] += 1
                if obs not in env.observation_space:
                    bad["obs_outside_space"] += 1
                obs, reward, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 4).astype(np.float32))
                if not np.isfinite(reward):
                    bad["non_finite_reward"] += 1
                if reward != sum(info["reward_terms"].values()):
                    bad["reward_not_sum"] += 1
                total += reward
                n += 1
                done = terminated or truncated
            if not np.all(np.isfinite(obs)):
                bad["non_finite_obs"] += 1
            outcomes[info["outcome"]] += 1
            reasons[info["reason"].split(":")[0]] += 1  # "hard touchdown: sink rate ..." -> one line
            lengths.append(n)
            returns.append(total)
            sim_s.append(info["t_s"])
        except Exception as exc:  # counted and reported: the point of the script
            bad["exceptions"] += 1
            errors.append(f"seed {int(ep_seed)}: {type(exc).__name__}: {exc}")
    wall = time.perf_counter() - t0
    env.close()
    return {
        "episodes": episodes,
        "wall_s": wall,
        "steps": int(np.sum(lengths)),
        "sim_s": float(np.sum(sim_s)),
        "outcomes": outcomes,
        "reasons": reasons,
        "lengths": np.array(lengths),
        "returns": np.array(returns),
        "bad": bad,
        "errors": errors,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0, help="seed of the episode seeds and the actions")
    ap.add_argument("--randomization", choices=("off", "mild"), default="mild")
    ap.add_argument("--action-mode", choices=("surfaces", "attitude"), default="surfaces")
    ap.add_argument("--scenario", default="nominal")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.seed < 0:
        ap.error("--episodes must be >= 1 and --seed >= 0")
    r = run(args.episodes, seed=args.seed, randomization=args.randomization, action_mode=args.action_mode, scenario=args.scenario)
    L, R = r["lengths"], r["returns"]
    print(f"{r['episodes']} random-action episodes of landsim/ApproachFast-v0 ({args.scenario}, {args.action_mode}, "
          f"randomization {args.randomization}, seed {args.seed}) in {r['wall_s']:.1f} s")
    print(f"  {r['steps']} steps ({r['steps'] / r['wall_s']:.0f} steps/s incl. resets), {r['sim_s']:.0f} simulated s")
    if L.size:
        print(f"  episode length: mean {L.mean():.0f}, min {L.min()}, max {L.max()} steps; "
              f"return: mean {R.mean():.1f}, min {R.min():.1f}, max {R.max():.1f}")
    print("  outcomes: " + ", ".join(f"{k} {v}" for k, v in r["outcomes"].most_common()))
    for reason, count in r["reasons"].most_common():
        print(f"    {count:5d}  {reason}")
    print("  checks: " + ", ".join(f"{k} {v}" for k, v in r["bad"].items()))
    for line in r["errors"][:10]:
        print(f"    {line}")
    return 0 if not any(r["bad"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
