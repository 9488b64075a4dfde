"""Saved Stable-Baselines3 policies: saving with the env settings, loading as a controller.

``policies/train_ppo.py`` saves a model with :func:`save_policy`, which stores
the env settings the policy was trained with (``landsim_env`` in the .zip's
``data``: env ID, action mode, observation source, observation version). A
saved .zip then flies as a landsim controller (``reset(scenario)``,
``act(nav) -> Controls``) through :func:`load_policy_controller` -- which is what
``landsim.controllers.load_controller("policy.zip")`` and so ``python -m
landsim run --controller policy.zip`` use: the observation is built from the
NavState exactly as the env builds it (:class:`landsim.envs.interface.ApproachInterface`),
and the action goes through the same action mode.

Needs the ``rl`` extra (``pip install 'landsim[rl]'``: Stable-Baselines3 and torch).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from landsim.envs.interface import (
    OBSERVATION_FIELDS,
    OBSERVATION_VERSION,
    ApproachInterface,
)
from landsim.scenario import Scenario
from landsim.state import NavState
from landsim.world.dynamics import Controls

__all__ = ["ALGORITHMS", "save_policy", "read_env_settings", "PolicyController", "load_policy_controller"]

#: Stable-Baselines3 algorithms a saved .zip may hold (by class name).
ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")

_KEY = "landsim_env"


def _sb3():
    try:
        import stable_baselines3
    except ImportError:
        raise ValueError(
            "a saved policy (.zip) needs Stable-Baselines3 and torch: pip install 'landsim[rl]' "
            "(torch==2.13.0 CPU build)"
        ) from None
    return stable_baselines3


def save_policy(model, path, *, env_id: str, action_mode: str, observation: str) -> Path:
    """Save ``model`` (an SB3 algorithm) to ``path`` (.zip) with the env settings it was trained with."""
    settings = {
        "env_id": env_id,
        "action_mode": action_mode,
        "observation": observation,
        "observation_version": OBSERVATION_VERSION,
        "algorithm": type(model).__name__,
    }
    setattr(model, _KEY, settings)
    path = Path(path)
    model.save(path)
    return path if path.suffix == ".zip" else path.with_suffix(path.suffix + ".zip")


def read_env_settings(path) -> dict[str, Any]:
    """The env settings stored in a saved .zip (defaults for a model saved without them)."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data").decode("utf-8"))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise ValueError(f"'{path}' is not a Stable-Baselines3 .zip: {exc}") from None
    settings = data.get(_KEY)
    defaults = {"env_id": None, "action_mode": "surfaces", "observation": "estimate", "observation_version": OBSERVATION_VERSION, "algorithm": "PPO"}
    if not isinstance(settings, dict):
        return defaults
    return {**defaults, **settings}


class PolicyController:
    """An SB3 model (observation -> action) flown as a landsim controller (NavState -> Controls).

    Args:
        model: a loaded SB3 algorithm whose observation space is the env's ``Box(22,)``.
        action_mode: the env's action mode the model was trained with.
        deterministic: use the mean action (default) rather than sampling.
    """

    def __init__(self, model, *, action_mode: str = "surfaces", deterministic: bool = True):
        shape = getattr(model.observation_space, "shape", None)
        if shape != (len(OBSERVATION_FIELDS),):
            raise ValueError(
                f"the policy's observation space is {model.observation_space}, not the env's Box({len(OBSERVATION_FIELDS)},): "
                "a policy that needs the camera image cannot fly without the env"
            )
        if getattr(model.action_space, "shape", None) != (4,):
            raise ValueError(f"the policy's action space is {model.action_space}, not the env's Box(-1, 1, (4,))")
        self.model = model
        self.deterministic = deterministic
        self.interface = ApproachInterface(action_mode=action_mode)

    def reset(self, scenario: Scenario) -> None:
        self.interface.reset(scenario)

    def act(self, nav: NavState) -> Controls:
        obs = self.interface.observe(nav)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        a = np.asarray(action, dtype=np.float64).reshape(4)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"the policy returned a non-finite action {a.tolist()}")
        return self.interface.controls(np.clip(a, -1.0, 1.0), nav)


def load_policy_controller(path, *, deterministic: bool = True) -> PolicyController:
    """Load a saved SB3 .zip as a controller (see the module docstring).

    Raises:
        ValueError: no such file, not an SB3 .zip, an unknown algorithm, a
            policy for another observation, or Stable-Baselines3 missing.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy file '{path}' does not exist: check the path")
    settings = read_env_settings(path)
    if settings["observation_version"] != OBSERVATION_VERSION:
        raise ValueError(
            f"'{path}' was trained on observation version {settings['observation_version']}, "
            f"this landsim has version {OBSERVATION_VERSION}: retrain it"
        )
    algo_name = settings["algorithm"]
    if algo_name not in ALGORITHMS:
        raise ValueError(f"'{path}': algorithm {algo_name!r} is not one of {', '.join(ALGORITHMS)}")
    sb3 = _sb3()
    model = getattr(sb3, algo_name).load(path, device="cpu")
    return PolicyController(model, action_mode=settings["action_mode"], deterministic=deterministic)
