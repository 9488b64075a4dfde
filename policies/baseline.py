"""The baseline landing autopilot, as a controller file (``--controller baseline``).

The autopilot itself lives in :mod:`landsim.control.baseline`, beside the
guidance laws and inner loops that the Gymnasium env's observation and its
attitude action mode share with it; this file is what the controller loader
finds by name, and the shape of a controller file of your own: a
``make_controller()`` returning an object with ``reset(scenario)`` and
``act(nav) -> Controls``.
"""

from landsim.control.baseline import AutopilotGains, BaselineAutopilot


__all__ = ["AutopilotGains", "BaselineAutopilot", "make_controller"]


def make_controller(**kwargs) -> BaselineAutopilot:
    """The baseline autopilot (keyword arguments: those of :class:`BaselineAutopilot`)."""
    return BaselineAutopilot(**kwargs)
