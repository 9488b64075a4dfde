"""landsim: closed-loop vision-based landing simulation for small fixed-wing UAVs.

The package's rooms follow one step's data path (see the README's architecture):

    scenario -> world (JSBSim) -> sensing -> vision -> nav (filter) -> control
             -> sim (the core loop) -> shells: cli, envs (Gymnasium), io (record, report)

Importing ``landsim`` or any room of the core imports neither Gymnasium nor
Rerun. The Gymnasium IDs are registered by ``import landsim.envs`` (or
``gymnasium.register_envs(landsim.envs)``).
"""

from landsim.version import __version__

__all__ = ["__version__"]
