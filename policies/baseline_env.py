"""The baseline autopilot as a policy for landsim's Gymnasium envs: observation -> action.

    import gymnasium as gym
    import landsim.envs  # registers the IDs
    from landsim.controllers import load_controller  # or: from policies.baseline_env import BaselineEnvPolicy

    env = gym.make("landsim/ApproachFast-v0")
    policy = load_controller("baseline_env")          # a BaselineEnvPolicy
    obs, info = env.reset(seed=0)
    policy.reset(env.unwrapped.episode_scenario)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated

It rebuilds a ``NavState`` from the observation vector
(``landsim.envs.interface.nav_from_observation``: the inverse scaling, with the
clock counted in control periods) and asks :class:`BaselineAutopilot` for the
controls, which are the action of ``action_mode="surfaces"``. The scenario at
``reset`` gives the glide-path angle and approach airspeed the autopilot
flies; pass the episode's (``env.unwrapped.episode_scenario``) so that a
randomised airspeed is flown as the env drew it.

Also usable as a plain landsim controller (``reset(scenario)``, ``act(nav)``),
which just delegates to the autopilot, so ``make_controller()`` is defined too.
"""

from __future__ import annotations

import numpy as np

from landsim.controllers import load_controller
from landsim.envs.interface import nav_from_observation
from landsim.scenario import Scenario

__all__ = ["BaselineEnvPolicy", "make_policy", "make_controller"]


class BaselineEnvPolicy:
    """Observation (``Box(22,)`` of landsim/Approach*-v0) -> surfaces action, by the baseline autopilot."""

    def __init__(self):
        self.autopilot = load_controller("baseline")
        self._dt = 1.0 / 40.0
        self._t = 0.0

    def reset(self, scenario: Scenario) -> None:
        """Start an episode of ``scenario`` (the episode's, as randomised)."""
        self.autopilot.reset(scenario)
        self._dt = 1.0 / scenario.sensors.control_hz
        self._t = 0.0

    def __call__(self, obs) -> np.ndarray:
        """The action (float32, shape (4,)) for one observation."""
        state = obs["state"] if isinstance(obs, dict) else obs
        nav = nav_from_observation(state, t_s=self._t)
        self._t += self._dt
        return self.autopilot.act(nav).as_array().astype(np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """Stable-Baselines3's signature: ``(action, state)`` for one (unbatched) observation."""
        return self(obs), state

    # --- as a landsim controller (reads a NavState directly)
    def act(self, nav):
        return self.autopilot.act(nav)


def make_policy() -> BaselineEnvPolicy:
    return BaselineEnvPolicy()


def make_controller() -> BaselineEnvPolicy:
    """Entry point of ``load_controller("baseline_env")``."""
    return BaselineEnvPolicy()
