"""Train a Stable-Baselines3 PPO policy on landsim/ApproachFast-v0 and save it as a .zip.

    python policies/train_ppo.py --steps 200000 --seed 0 --out ppo_approach.zip
    python -m landsim run nominal --controller ppo_approach.zip     # fly it
    python policies/evaluate.py --controller ppo_approach.zip --compare --seeds 10

Needs the ``rl`` extra (``pip install '.[rl]'``: Stable-Baselines3 and torch).
The saved .zip carries the env settings it was trained with (action mode,
observation source), so ``load_controller`` flies it on the same observation.
Shows a progress bar while training (``--no-progress`` to switch it off);
prints the training figures (steps, wall time, episodes, mean episode reward)
and a short deterministic evaluation.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

import landsim.envs  # noqa: F401  (registers the env IDs)
from landsim.envs import APPROACH_FAST_ID, Randomization

RANDOMIZATIONS = {"off": Randomization, "mild": Randomization.mild}


def _env_kwargs(args) -> dict:
    return {
        "scenario": args.scenario,
        "action_mode": args.action_mode,
        "observation": args.observation,
        "randomization": RANDOMIZATIONS[args.randomization](),
    }


def _progress_callback(bar):
    """An SB3 callback that advances the tqdm ``bar`` to the model's step
    count after each rollout, with the mean reward of recent episodes."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            bar.update(self.model.num_timesteps - bar.n)
            rewards = [ep["r"] for ep in self.model.ep_info_buffer]
            if rewards:
                bar.set_postfix(mean_episode_reward=f"{np.mean(rewards):.1f}", refresh=False)

    return Progress()


def train(args) -> dict:
    """Train and save; returns the figures printed by :func:`main`."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger
    from tqdm import tqdm

    from landsim.envs.sb3 import save_policy

    torch.set_num_threads(args.threads)
    env_kwargs = _env_kwargs(args)
    venv = make_vec_env(APPROACH_FAST_ID, n_envs=args.n_envs, seed=args.seed, env_kwargs=env_kwargs)
    n_steps = max(64, min(args.n_steps, args.steps // args.n_envs))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(64, n_steps * args.n_envs),
        learning_rate=args.learning_rate,
        gamma=0.995,
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    # A logger without outputs: SB3's default one makes an empty SB3-<date>
    # folder in the temp directory on every learn() call.
    model.set_logger(Logger(folder=None, output_formats=[]))
    t0 = time.perf_counter()
    with tqdm(total=args.steps, desc="training PPO", unit="step", disable=not args.progress, mininterval=1.0) as bar:
        model.learn(total_timesteps=args.steps, progress_bar=False, callback=_progress_callback(bar))
    wall = time.perf_counter() - t0
    out = save_policy(model, args.out, env_id=APPROACH_FAST_ID, action_mode=args.action_mode, observation=args.observation)
    ep_rewards = [ep["r"] for ep in model.ep_info_buffer]
    figures = {
        "steps": int(model.num_timesteps),
        "wall_s": wall,
        "steps_per_s": model.num_timesteps / wall,
        "episodes_last": len(ep_rewards),
        "mean_episode_reward_last": float(np.mean(ep_rewards)) if ep_rewards else float("nan"),
        "out": out,
    }
    venv.close()

    # Deterministic evaluation on fresh seeds.
    env = gym.make(APPROACH_FAST_ID, **env_kwargs)
    outcomes, rewards, lengths = Counter(), [], []
    for k in range(args.eval_episodes):
        obs, _ = env.reset(seed=10_000 + args.seed * 1000 + k)
        total, n, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, info = env.step(action)
            total, n, done = total + r, n + 1, terminated or truncated
        outcomes[info["outcome"]] += 1
        rewards.append(total)
        lengths.append(n)
    env.close()
    figures.update(eval_outcomes=dict(outcomes), eval_mean_reward=float(np.mean(rewards)) if rewards else float("nan"),
                   eval_mean_length=float(np.mean(lengths)) if lengths else float("nan"))
    return figures


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000, help="environment steps to train (default 200000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="ppo_approach.zip", help="where to save the policy (.zip)")
    ap.add_argument("--scenario", default="nominal", help="built-in scenario or .toml path (default nominal)")
    ap.add_argument("--action-mode", choices=("surfaces", "attitude"), default="surfaces")
    ap.add_argument("--observation", choices=("estimate", "truth"), default="estimate")
    ap.add_argument("--randomization", choices=sorted(RANDOMIZATIONS), default="off")
    ap.add_argument("--n-envs", type=int, default=1, help="environments in the (in-process) vector env")
    ap.add_argument("--n-steps", type=int, default=2048, help="PPO rollout length per env")
    ap.add_argument("--learning-rate", type=float, default=3e-4)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest for this small network)")
    ap.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar while training")
    args = ap.parse_args(argv)
    for name in ("steps", "n_envs", "n_steps", "threads"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1")
    if args.seed < 0 or args.eval_episodes < 0:
        ap.error("--seed and --eval-episodes must be >= 0")
    if Path(args.out).suffix != ".zip":
        ap.error(f"--out {args.out}: give a .zip path")
    f = train(args)
    print(f"PPO on {APPROACH_FAST_ID} ({args.scenario}, {args.action_mode}, randomization {args.randomization}), seed {args.seed}")
    print(f"  trained {f['steps']} steps in {f['wall_s']:.1f} s ({f['steps_per_s']:.0f} steps/s); "
          f"last {f['episodes_last']} episodes: mean reward {f['mean_episode_reward_last']:.1f}")
    print(f"  evaluation, {args.eval_episodes} deterministic episodes: mean reward {f['eval_mean_reward']:.1f}, "
          f"mean length {f['eval_mean_length']:.0f} steps, outcomes {f['eval_outcomes']}")
    print(f"  saved {f['out']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
