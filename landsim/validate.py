"""Validation helpers shared by the configuration dataclasses and sensor models:
each checks one value, returns it in canonical form and raises a
``ValueError`` that names the field and what it must be.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from landsim.clock import PHYSICS_HZ

__all__ = [
    "non_negative",
    "positive",
    "finite_array",
    "triple",
    "divisor_rate_hz",
    "generator",
    "readonly",
]


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def non_negative(value, name: str, *, allow_inf: bool = True) -> float:
    """``value`` as a float >= 0 (inf allowed unless ``allow_inf=False``); NaN fails."""
    v = _number(value, name)
    if not (v >= 0.0) or (math.isinf(v) and not allow_inf):
        finite = "" if allow_inf else " finite"
        raise ValueError(f"{name} must be a non-negative{finite} number, got {value!r}")
    return v


def positive(value, name: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float > 0 (finite unless ``allow_inf=True``); NaN fails."""
    v = _number(value, name)
    if not (v > 0.0) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be a positive finite number{' or inf' if allow_inf else ''}, got {value!r}")
    return v


def finite_array(value, shape: tuple[int, ...], name: str, *, read_only: bool = False) -> np.ndarray:
    """``value`` as a float array of ``shape`` with finite entries (a copy, made
    read-only with ``read_only=True``; otherwise no copy when it already is one)."""
    try:
        a = np.array(value, dtype=float) if read_only else np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite array of shape {shape}, got {value!r}") from exc
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite array of shape {shape}, got {value!r}")
    if read_only:
        a.setflags(write=False)
    return a


def triple(value, name: str) -> tuple[float, float, float]:
    try:
        a = tuple(float(x) for x in value)
    except TypeError as exc:
        raise ValueError(f"{name} must be a sequence of three numbers, got {value!r}") from exc
    if len(a) != 3 or not all(math.isfinite(x) and x >= 0.0 for x in a):
        raise ValueError(f"{name} must be three finite numbers >= 0, got {value!r}")
    return a


def divisor_rate_hz(rate_hz, name: str) -> int:
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, np.integer)):
        raise ValueError(f"{name} must be an integer number of Hz dividing {PHYSICS_HZ}, got {rate_hz!r}")
    r = int(rate_hz)
    if r < 1 or PHYSICS_HZ % r:
        divisors = [d for d in range(1, PHYSICS_HZ + 1) if PHYSICS_HZ % d == 0]
        raise ValueError(f"{name} = {rate_hz!r} must divide the physics rate {PHYSICS_HZ} Hz: one of {divisors}")
    return r


def generator(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator (see landsim.rng.make_rng), got {type(rng).__name__}")
    return rng


def readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)




# Arrays of the vision solvers (landsim.vision): points, vectors, matrices, rotations.


def vector(value, n: int, name: str) -> np.ndarray:
    """``value`` (any array of ``n`` numbers, e.g. (n,) or (1, n)) as a finite float array of shape (n,)."""
    try:
        flat = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {n} numbers, got {value!r}") from exc
    return finite_array(flat, (n,), name)

def points2(value, name: str) -> np.ndarray:
    """``value`` as a finite float array of N 2-D points, shape (N, 2)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an (N, 2) array of numbers") from exc
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def rotation(value, name: str, *, tol: float) -> np.ndarray:
    """``value`` as a (3, 3) proper rotation: finite, orthonormal within
    ``tol`` (largest entry of ``|R^T R - I|``) and det R > 0."""
    a = finite_array(value, (3, 3), name)
    if np.max(np.abs(a.T @ a - np.eye(3))) > tol or np.linalg.det(a) < 0.0:
        raise ValueError(f"{name} is not a proper rotation matrix (orthonormal, det +1) within {tol}")
    return a


__all__ += ["vector", "points2", "rotation"]
