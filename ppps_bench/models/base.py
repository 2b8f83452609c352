"""Common base of the learned compensation models: validation, standardization, persistence."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError

from ppps_bench.models._scaling import Standardizer
from ppps_bench.models.persistence import load_model, save_model
from ppps_bench.models.reference import check_xy


class Compensator(RegressorMixin, BaseEstimator):
    """A scikit-learn regressor from poses X (N, 6) [mm, deg] to drive errors Y (N, 6) mm.

    Subclasses implement ``_fit_standardized(Z, U)`` and ``_predict_standardized(Z)`` on
    ``Z = (X - mean) / std`` and ``U = (Y - mean) / std`` (column-wise, training statistics,
    stored as ``x_scaler_`` and ``y_scaler_``), or override ``fit``/``predict`` entirely.
    """

    def _validate_params(self) -> None:
        """Raise ``ValueError`` naming a bad constructor argument (default: nothing to check)."""

    def fit(self, X: Any, Y: Any) -> Self:
        """Validate, standardize, fit on ``(Z, U)``."""
        Xa, Ya = check_xy(X, Y)
        self._validate_params()
        self.x_scaler_ = Standardizer.fit(Xa)
        self.y_scaler_ = Standardizer.fit(Ya)
        self.n_features_in_ = Xa.shape[1]
        self._fit_standardized(self.x_scaler_.transform(Xa), self.y_scaler_.transform(Ya))
        return self

    def predict(self, X: Any) -> np.ndarray:
        """Predicted drive errors (N, 6) mm."""
        self._check_fitted()
        Xa, _ = check_xy(X)
        return self.y_scaler_.inverse(self._predict_standardized(self.x_scaler_.transform(Xa)))

    def _fit_standardized(self, Z: np.ndarray, U: np.ndarray) -> None:
        raise NotImplementedError

    def _predict_standardized(self, Z: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _check_fitted(self) -> None:
        if not hasattr(self, "n_features_in_"):
            raise NotFittedError(f"{type(self).__name__} is not fitted yet: call fit(X, Y) first")

    def save(self, path: str | Path) -> Path:
        """Write params and fitted state to ``path`` (joblib; see :mod:`.persistence`)."""
        return save_model(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """Load a model saved by :meth:`save`; the file must hold this very class."""
        return load_model(path, expected=cls)
