"""Per-column standardization ``z = (a - mean) / scale`` and the seeded validation split."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Standardizer:
    """Column means and scales; a constant column gets scale 1 so it maps to 0.

    ``mean`` and ``scale`` have the shape of one row of the fitted array: ``()`` for 1-D data.
    """

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, a: np.ndarray) -> Standardizer:
        mean = a.mean(axis=0)
        std = a.std(axis=0)
        tiny = std <= 1e-12 * np.maximum(np.abs(mean), 1.0)
        return cls(mean, np.where(tiny, 1.0, std))

    def transform(self, a: np.ndarray) -> np.ndarray:
        return (a - self.mean) / self.scale

    def inverse(self, z: np.ndarray) -> np.ndarray:
        return z * self.scale + self.mean


def validation_size(n: int, fraction: float) -> int:
    """Samples held out by :func:`validation_split`: ``max(1, round(fraction * n))``."""
    return max(1, round(fraction * n))


def min_samples_for_split(fraction: float, n_fit: int) -> int:
    """Smallest ``n`` whose :func:`validation_split` leaves ``n_fit`` samples to fit on.

    ``n - validation_size(n)`` never decreases with ``n`` (``fraction < 1``), so the first
    ``n`` found counting up is the minimum.
    """
    n = n_fit + 1
    while n - validation_size(n, fraction) < n_fit:
        n += 1
    return n


def validation_split(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded split of ``range(n)`` into (fit, validation) indices, validation >= 1 sample."""
    perm = np.random.default_rng(seed).permutation(n)
    n_val = validation_size(n, fraction)
    if n - n_val < 1:
        raise ValueError(f"validation_fraction={fraction} leaves no samples to fit on (n={n})")
    return perm[n_val:], perm[:n_val]
