"""Checks of a fitted state (the attributes ending in ``_``) before a model uses it.

:meth:`~.base.Compensator._check_state` of each model calls these on the state read from a
file (:func:`~.persistence.load_model`); each raises ``ValueError`` naming the attribute at
fault and what is wrong with it.
"""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral
from typing import Any

import numpy as np

from ppps_bench.models._scaling import Standardizer

#: a dimension of an expected shape: a size, a symbol (``"K"``) or a symbol plus an offset
#: (``"K+1"``); a symbol is bound to the size where it first occurs
Dim = int | str


def require(state: Mapping[str, Any], names: tuple[str, ...]) -> None:
    """Every attribute of ``names`` is in ``state``."""
    missing = [n for n in names if n not in state]
    if missing:
        raise ValueError(f"missing fitted attribute(s) {', '.join(missing)}")


def check_int(state: Mapping[str, Any], name: str, low: int = 1) -> int:
    """``state[name]`` is an integer ``>= low`` (bools refused)."""
    value = state[name]
    if isinstance(value, bool) or not isinstance(value, Integral) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _split(dim: str) -> tuple[str, int]:
    """``"K+1"`` -> ``("K", 1)``; ``"K"`` -> ``("K", 0)``."""
    symbol, _, offset = dim.partition("+")
    return symbol, int(offset or 0)


def check_arrays(
    state: Mapping[str, Any],
    shapes: Mapping[str, tuple[Dim, ...]],
    dims: Mapping[str, int] | None = None,
) -> dict[str, int]:
    """Each ``state[name]`` is a finite float array of shape ``shapes[name]``.

    Symbols in the shapes are bound by ``dims`` or where they first occur, so
    ``{"centers_": ("K", "d"), "weights_": ("K+1", "m")}`` checks both arrays against one K.
    Returns the bound symbols.
    """
    bound = dict(dims or {})
    origin = dict.fromkeys(bound, "the fitted inputs/outputs")
    require(state, tuple(shapes))
    for name, spec in shapes.items():
        arr = state[name]
        if not isinstance(arr, np.ndarray) or arr.dtype.kind != "f":
            raise ValueError(f"{name} must be a float array, got {type(arr).__name__}")
        wanted = f"({', '.join(map(str, spec))}{',' if len(spec) == 1 else ''})"
        if arr.ndim != len(spec):
            raise ValueError(f"{name} has shape {arr.shape}, expected {wanted}")
        symbolic = [(i, *_split(d)) for i, d in enumerate(spec) if isinstance(d, str)]
        for i, symbol, offset in symbolic:
            if symbol not in bound:
                bound[symbol], origin[symbol] = arr.shape[i] - offset, name
        expected = list(spec)
        for i, symbol, offset in symbolic:
            expected[i] = bound[symbol] + offset
        if arr.shape != tuple(expected):
            sources = ", ".join(
                f"{sym} from {origin[sym]}"
                for sym in dict.fromkeys(symbol for _, symbol, _ in symbolic)
            )
            given = f" ({sources})" if sources else ""
            raise ValueError(
                f"{name} has shape {arr.shape}, expected {wanted} = {tuple(expected)}{given}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} has non-finite entries")
    return bound


def check_scaler(
    state: Mapping[str, Any], name: str, shape: tuple[int, ...] | None
) -> Standardizer:
    """``state[name]`` is a :class:`Standardizer` of finite means and positive scales.

    ``shape`` is the expected shape of its mean (``None``: ``()`` or ``(m,)``, any m >= 1).
    """
    scaler = state[name]
    if not isinstance(scaler, Standardizer):
        raise ValueError(f"{name} must be a Standardizer, got {type(scaler).__name__}")
    mean, scale = np.asarray(scaler.mean), np.asarray(scaler.scale)
    ok = mean.ndim == 0 or (mean.ndim == 1 and mean.size >= 1)
    if shape is not None:
        ok = mean.shape == shape
    if not ok or scale.shape != mean.shape:
        raise ValueError(
            f"{name} has mean shape {mean.shape} and scale shape {scale.shape}, expected "
            f"{shape if shape is not None else '() or (m,)'}"
        )
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
        raise ValueError(f"{name} needs finite means and finite positive scales")
    return scaler
