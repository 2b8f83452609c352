"""Reference "models" that bracket every result: no compensation and the exact oracle."""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin

from ppps_bench.checks import as_batch


def check_xy(X: Any, Y: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Validate poses X (N, 6) [mm, deg] and, if given, drive errors Y (N, 6) mm."""
    Xa, _ = as_batch(X, "X (poses)", "[x, y, z mm, alpha, beta, gamma deg]")
    if Y is None:
        return Xa, None
    Ya, _ = as_batch(Y, "Y (drive errors)", "[dx1, dy1, dy2, dz1, dz2, dz3] mm")
    if Ya.shape[0] != Xa.shape[0]:
        raise ValueError(f"X and Y must have the same number of rows, got {len(Xa)} and {len(Ya)}")
    return Xa, Ya


class NoCompensation(RegressorMixin, BaseEstimator):
    """Predicts a zero drive error: the uncompensated mechanism."""

    def fit(self, X: Any, Y: Any) -> NoCompensation:
        check_xy(X, Y)
        self.n_features_in_ = 6
        return self

    def predict(self, X: Any) -> np.ndarray:
        Xa, _ = check_xy(X)
        return np.zeros_like(Xa)


class Oracle(RegressorMixin, BaseEstimator):
    """Predicts the exact drive error ``IK_real(P) - IK_nom(P)`` of a simulated cell.

    ``cell`` is a :class:`ppps_bench.simulation.Cell`; ``fit`` learns nothing. Compensating
    with the oracle must leave a residual of the Newton tolerance, which proves the pipeline's
    algebra (DESIGN.md §5).
    """

    def __init__(self, cell: Any = None) -> None:
        self.cell = cell

    def fit(self, X: Any, Y: Any) -> Oracle:
        if self.cell is None:
            raise ValueError("Oracle needs the simulated cell: Oracle(cell=...)")
        check_xy(X, Y)
        self.n_features_in_ = 6
        return self

    def predict(self, X: Any) -> np.ndarray:
        Xa, _ = check_xy(X)
        return self.cell.drive_error(Xa)
