"""Where landsim's data folders are, in a source checkout and when installed.

``pip install .`` copies the top-level ``aircraft/``, ``targets/``,
``policies/`` and ``campaigns/`` folders into the installed package as ``landsim/aircraft`` etc.
(see ``[tool.setuptools]`` in pyproject.toml). In a source checkout they sit
beside the package. Code asks this module and never builds such paths itself.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"landsim's '{name}/' folder is missing (looked in {_PACKAGE} and {_PACKAGE.parent}); "
        "reinstall landsim with `pip install .` from a full checkout"
    )


def aircraft_dir() -> Path:
    """Folder holding JSBSim aircraft definitions (``<name>/<name>.xml``)."""
    return _data_dir("aircraft")


def targets_dir() -> Path:
    """Folder holding coded-target definitions (TOML)."""
    return _data_dir("targets")


def policies_dir() -> Path:
    """Folder holding controllers (the baseline autopilot, trained policies)."""
    return _data_dir("policies")


def scenarios_dir() -> Path:
    """Folder holding the built-in scenarios (TOML), part of the package."""
    return _PACKAGE / "scenarios"


def campaigns_dir() -> Path:
    """Folder holding the example campaign specs (TOML)."""
    return _data_dir("campaigns")
