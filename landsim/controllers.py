"""Finding and loading controllers (the baseline autopilot, user policies).

Controllers live in ``policies/`` as plain Python files that define
``make_controller()``; they import landsim, never the other way round. A
controller is named by a file stem in ``policies/`` (``"baseline"``), by the
path of a ``.py`` file of the user's, or by the path of a Stable-Baselines3
policy saved as a ``.zip`` (``policies/train_ppo.py``), which flies on the
observation the Gymnasium env builds from the NavState (``landsim.envs.sb3``;
needs the ``rl`` extra).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from landsim.paths import policies_dir

__all__ = ["load_controller", "DEFAULT_CONTROLLER"]

DEFAULT_CONTROLLER = "baseline"


def _load_module(path: Path):
    name = f"landsim_policy_{path.stem.replace('-', '_')}"
    if name in sys.modules and getattr(sys.modules[name], "__file__", None) == str(path):
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ValueError(f"cannot import controller file {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        del sys.modules[name]
        raise ValueError(f"controller file '{path}' has a syntax error at line {exc.lineno}: {exc.msg}") from None
    except Exception as exc:  # noqa: BLE001 - whatever a user's file raises at import is reported, not a traceback
        del sys.modules[name]
        raise ValueError(f"controller file '{path}' cannot be imported: {type(exc).__name__}: {exc}") from None
    return module


def load_controller(spec: str = DEFAULT_CONTROLLER, **kwargs):
    """Make a controller from a name in ``policies/``, a ``.py`` path or a saved policy ``.zip``.

    A ``.py`` file must define ``make_controller(**kwargs)`` returning an
    object with ``reset(scenario)`` and ``act(nav) -> Controls``. A ``.zip``
    is loaded by :func:`landsim.envs.sb3.load_policy_controller` (``kwargs``:
    ``deterministic``).

    Raises:
        ValueError: no such controller, the file cannot be imported (a syntax
            error, an exception at import), it defines no ``make_controller``
            or that raises, or the .zip cannot be loaded (the message says why).
    """
    path = Path(spec)
    if path.suffix == ".zip":
        from landsim.envs.sb3 import load_policy_controller

        return load_policy_controller(path, **kwargs)
    if path.suffix != ".py":
        candidate = policies_dir() / f"{spec}.py"
        if not candidate.is_file():
            known = sorted(
                p.stem
                for p in policies_dir().glob("*.py")
                if not p.stem.startswith("_") and "def make_controller" in p.read_text(encoding="utf-8")
            )
            raise ValueError(
                f"no controller named '{spec}': use one of {', '.join(known)}, the path of a .py file "
                "or of a saved policy .zip"
            )
        path = candidate
    if not path.is_file():
        raise ValueError(f"controller file '{path}' does not exist: check the path")
    module = _load_module(path.resolve())
    factory = getattr(module, "make_controller", None)
    if factory is None:
        raise ValueError(f"controller file '{path}' defines no make_controller() function")
    try:
        return factory(**kwargs)
    except Exception as exc:  # noqa: BLE001 - as at import
        raise ValueError(f"make_controller() of '{path}' raised {type(exc).__name__}: {exc}") from None
