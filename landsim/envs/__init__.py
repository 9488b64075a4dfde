"""Gymnasium environments of landsim, registered when this package is imported.

    import gymnasium as gym
    import landsim.envs

    gym.register_envs(landsim.envs)  # Gymnasium's convention (import alone registers too)

    env = gym.make("landsim/ApproachFast-v0", scenario="nominal")
    obs, info = env.reset(seed=0)

IDs (see :class:`landsim.envs.approach.ApproachEnv` for the spec):

* ``landsim/Approach-v0`` -- the camera rendered with pyrender at the camera
  rate within the vision range; by default (``observation="estimate"``) the
  detector, the vision solver and the filter run in the loop on those images.
  ``include_image=True`` adds the image.
* ``landsim/ApproachFast-v0`` -- no rendering, for training at physics speed:
  the filter is fed fast-mode vision fixes (exact marker projection plus pixel
  noise); with ``observation="truth"`` it flies without sensors.

This package's ``__init__`` stays light: it imports Gymnasium and registers
the IDs; the env module, and with it JSBSim, is imported on first use. The
core (``import landsim``, ``landsim.sim`` and everything below it) never
imports Gymnasium.
"""

from __future__ import annotations

__all__ = [
    "APPROACH_ID",
    "APPROACH_FAST_ID",
    "ENV_IDS",
    "register_envs",
    "ApproachEnv",
    "Randomization",
    "RewardConfig",
]

APPROACH_ID = "landsim/Approach-v0"
APPROACH_FAST_ID = "landsim/ApproachFast-v0"
ENV_IDS = (APPROACH_ID, APPROACH_FAST_ID)

_ENTRY_POINT = "landsim.envs.approach:ApproachEnv"


def register_envs() -> None:
    """Register the IDs with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, fast in ((APPROACH_ID, False), (APPROACH_FAST_ID, True)):
        if env_id not in gymnasium.registry:
            # No max_episode_steps: the scenario's [limits] time_s truncates the episode.
            gymnasium.register(id=env_id, entry_point=_ENTRY_POINT, kwargs={"fast": fast})


register_envs()


def __getattr__(name: str):
    if name == "Randomization":  # lives below the env (campaigns share it)
        from landsim.randomization import Randomization

        return Randomization
    if name in ("ApproachEnv", "RewardConfig"):
        from landsim.envs import approach

        return getattr(approach, name)
    raise AttributeError(f"module 'landsim.envs' has no attribute {name!r}")
