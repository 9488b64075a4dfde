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
    "triple",
    "divisor_rate_hz",
    "generator",
    "vec3",
    "readonly",
]


def non_negative(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not (v >= 0.0) or math.isnan(v):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def positive(value, name: str, *, allow_inf: bool = False) -> float:
    v = non_negative(value, name)
    if v <= 0.0 or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be a positive finite number{' or inf' if allow_inf else ''}, got {value!r}")
    return v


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
        raise ValueError(f"rng must be a numpy.random.Generator (see landsim.sim.make_rng), got {type(rng).__name__}")
    return rng


def vec3(value, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite array of shape (3,), got {value!r}")
    return a


def readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


