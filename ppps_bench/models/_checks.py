"""Constructor-argument checks of the compensation models; each raises ``ValueError`` naming it."""

from __future__ import annotations

import math
from collections.abc import Iterable
from numbers import Integral, Real


def check_int(name: str, value: object, low: int, high: int | None = None) -> int:
    """``value`` as int if it is an integer in ``[low, high]`` (bools rejected)."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def check_float(name: str, value: object, low: float = -math.inf, *, strict: bool = False) -> float:
    """``value`` as float if it is finite and ``>= low`` (``> low`` when ``strict``)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < low or (strict and v == low):
        raise ValueError(
            f"{name} must be a finite number {'>' if strict else '>='} {low}, got {v!r}"
        )
    return v


def check_fraction(name: str, value: object) -> float:
    """``value`` as float in the open interval (0, 1)."""
    v = check_float(name, value, 0.0, strict=True)
    if v >= 1.0:
        raise ValueError(f"{name} must be in (0, 1), got {v!r}")
    return v


def check_positive_range(name: str, value: object) -> tuple[float, float]:
    """``value`` as ``(low, high)`` with ``0 < low < high``."""
    try:
        lo, hi = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    lo = check_float(name, lo, 0.0, strict=True)
    hi = check_float(name, hi, 0.0, strict=True)
    if not lo < hi:
        raise ValueError(f"{name} must be (low, high) with 0 < low < high, got {value!r}")
    return lo, hi


def check_choice(name: str, value: object, choices: Iterable[str]) -> str:
    """``value`` if it is one of ``choices``."""
    allowed = tuple(choices)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return str(value)


def check_seed(name: str, value: object) -> int:
    """An integer seed >= 0 (``None`` is refused: every model is seeded explicitly)."""
    return check_int(name, value, 0)
