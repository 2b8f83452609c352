"""Argument checks shared by the optimizers and samplers (each raises ``ValueError``)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from numbers import Integral, Real

import numpy as np


def check_int(name: str, value: object, low: int, high: int | None = None) -> int:
    """Return ``value`` as int if it is an integer in ``[low, high]`` (bools rejected)."""
    rng = f"[{low}, {'inf' if high is None else high}]"
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name} must be an integer in {rng}, got {value!r}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be an integer in {rng}, got {value!r}")
    return int(value)


def check_float(
    name: str,
    value: object,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
) -> float:
    """Return ``value`` as float if it is finite and in ``[low, high]`` (``(low, high]``)."""
    rng = f"{'(' if low_open else '['}{low}, {high}]"
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be a finite real number in {rng}, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < low or v > high or (low_open and v == low):
        raise ValueError(f"{name} must be a finite real number in {rng}, got {value!r}")
    return v


def check_choice(name: str, value: object, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``."""
    allowed = tuple(choices)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return str(value)


def check_seed(value: object) -> int:
    """Resolve ``seed`` (None, int >= 0 or ``numpy.random.Generator``) to an integer entropy."""
    if value is None:
        return int(np.random.SeedSequence().entropy)
    if isinstance(value, np.random.Generator):
        return int(value.integers(2**63))
    return check_int("seed", value, 0)


def check_bounds(lower: object, upper: object) -> tuple[np.ndarray, np.ndarray]:
    """Return finite 1-D float arrays with ``lower < upper`` element-wise."""
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    for name, arr in (("lower", lo), ("upper", hi)):
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    if lo.shape != hi.shape:
        raise ValueError(f"lower and upper must have the same shape, got {lo.shape} and {hi.shape}")
    if not np.all(lo < hi):
        bad = np.flatnonzero(lo >= hi).tolist()
        raise ValueError(f"lower must be < upper in every dimension; violated at indices {bad}")
    return lo, hi
