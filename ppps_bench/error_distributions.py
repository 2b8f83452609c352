"""Distributions of the 72 structural errors (DESIGN.md §3), declared as plain data.

Each block (``dM, Px, Py, Pz, dex, dey, dez, dS``) gets a :class:`BlockDistribution`;
per-chain overrides replace it for one chain. Scales are mm for the length/position blocks
and dimensionless for the direction blocks. ``scale`` multiplies everything.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ppps_bench.structural_errors import BLOCKS, StructuralErrors

KINDS = ("normal", "uniform", "fixed", "zero")


@dataclass(frozen=True)
class BlockDistribution:
    """``normal``: N(0, scale²); ``uniform``: U(-scale, scale); ``fixed``: every entry = scale;
    ``zero``: 0."""

    kind: str = "zero"
    scale: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"error distribution kind must be one of {KINDS}, got {self.kind!r}")
        if not np.isfinite(self.scale):
            raise ValueError(f"error distribution scale must be finite, got {self.scale}")
        if self.kind in ("normal", "uniform") and self.scale < 0:
            raise ValueError(f"{self.kind} error scale must be >= 0, got {self.scale}")
        object.__setattr__(self, "scale", float(self.scale))

    def sample(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        if self.kind == "normal":
            return rng.normal(0.0, self.scale, shape)
        if self.kind == "uniform":
            return rng.uniform(-self.scale, self.scale, shape)
        if self.kind == "fixed":
            return np.full(shape, self.scale)
        return np.zeros(shape)


def _as_block(value: Any, where: str) -> BlockDistribution:
    if isinstance(value, BlockDistribution):
        return value
    if isinstance(value, Mapping):
        unknown = set(value) - {"kind", "scale"}
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: kind, scale")
        return BlockDistribution(**dict(value))
    raise ValueError(f"{where} must be a mapping with kind and scale, got {value!r}")


@dataclass(frozen=True)
class ErrorDistribution:
    """Per-block distributions, per-chain overrides ``{chain (1-4): {block: ...}}``, a scale."""

    blocks: Mapping[str, Any] = field(default_factory=dict)
    chains: Mapping[Any, Mapping[str, Any]] = field(default_factory=dict)
    scale: float = 1.0

    def __post_init__(self) -> None:
        blocks = {}
        for name, value in dict(self.blocks).items():
            if name not in BLOCKS:
                raise ValueError(f"errors.blocks: unknown block {name!r}; allowed {list(BLOCKS)}")
            blocks[name] = _as_block(value, f"errors.blocks.{name}")
        chains: dict[int, dict[str, BlockDistribution]] = {}
        for chain, overrides in dict(self.chains).items():
            c = int(chain)
            if c not in (1, 2, 3, 4):
                raise ValueError(f"errors.chains: chain must be 1-4, got {chain!r}")
            chains[c] = {}
            for name, value in dict(overrides).items():
                if name not in BLOCKS:
                    raise ValueError(f"errors.chains.{c}: unknown block {name!r}")
                chains[c][name] = _as_block(value, f"errors.chains.{c}.{name}")
        if not (np.isfinite(self.scale) and self.scale >= 0):
            raise ValueError(f"errors.scale must be a finite number >= 0, got {self.scale}")
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "chains", chains)
        object.__setattr__(self, "scale", float(self.scale))

    def sample(self, rng: np.random.Generator) -> StructuralErrors:
        """Draw one error vector; block order and draw order are fixed (reproducible)."""
        values = {}
        for name, (_, shape) in BLOCKS.items():
            block = self.blocks.get(name, BlockDistribution())
            arr = block.sample(rng, shape)
            for c in sorted(self.chains):
                if name in self.chains[c]:
                    arr[c - 1] = self.chains[c][name].sample(rng, shape[1:])
            values[name] = arr * self.scale
        return StructuralErrors(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-ready description (for hashing and logging)."""
        return {
            "blocks": {k: [v.kind, v.scale] for k, v in self.blocks.items()},
            "chains": {
                str(c): {k: [v.kind, v.scale] for k, v in o.items()} for c, o in self.chains.items()
            },
            "scale": self.scale,
        }
