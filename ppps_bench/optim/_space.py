"""Map Optuna float/int distributions to a continuous box and back.

Internal coordinate of a parameter with range ``[low, high]`` and step ``s``:
``[low - s/2, high + s/2]`` for int and stepped float parameters (each grid value gets an equal
share of the box), ``[low, high]`` otherwise, then ``log`` of both ends when ``log=True``.
Back: ``exp`` if log, round to the step grid, clip to ``[low, high]``, cast int parameters.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from optuna.distributions import (
    BaseDistribution,
    FloatDistribution,
    IntDistribution,
    distribution_to_json,
)


def is_supported(distribution: BaseDistribution) -> bool:
    """Float and int distributions with more than one value."""
    return isinstance(distribution, FloatDistribution | IntDistribution) and not (
        distribution.single()
    )


class BoxSpace:
    """Continuous box for an ordered dict of supported distributions."""

    def __init__(self, search_space: dict[str, BaseDistribution]) -> None:
        self.names = list(search_space)
        self.distributions = [search_space[n] for n in self.names]
        bounds = [self._internal_bounds(d) for d in self.distributions]
        self.lower = np.array([b[0] for b in bounds], dtype=float)
        self.upper = np.array([b[1] for b in bounds], dtype=float)

    @staticmethod
    def _internal_bounds(d: BaseDistribution) -> tuple[float, float]:
        if not is_supported(d):
            raise ValueError(f"unsupported distribution {d!r}")
        step = d.step or 0.0
        low, high = d.low - step / 2, d.high + step / 2
        return (float(np.log(low)), float(np.log(high))) if d.log else (low, high)

    def signature(self) -> list[list[str]]:
        """``[[name, distribution JSON], ...]`` in coordinate order: detects a changed space."""
        pairs = zip(self.names, self.distributions, strict=True)
        return [[n, distribution_to_json(d)] for n, d in pairs]

    def to_params(self, x: np.ndarray) -> dict[str, Any]:
        """External parameter values of the internal point ``x``."""
        out: dict[str, Any] = {}
        for name, d, v in zip(self.names, self.distributions, x.tolist(), strict=True):
            value = float(np.exp(v)) if d.log else v
            if d.step is not None:
                value = d.low + round((value - d.low) / d.step) * d.step
            value = min(max(value, d.low), d.high)
            out[name] = round(value) if isinstance(d, IntDistribution) else value
        return out
