"""The extrapolation guard: a compensator may never command more than its data support.

``Guard(model, mode="clip", margin=0.1)`` fits ``model`` and records, from the training data
only, the per-drive range of the targets and the per-axis box of the inputs, each widened by
``margin`` of its width on both sides:

* ``clip``: every predicted drive correction is clipped to ``[low_k - m w_k, high_k + m w_k]``;
* ``project``: in addition, an input outside the training box is moved onto the box before
  the model sees it (the model is never asked to extrapolate).

:meth:`Guard.flags` says, for given inputs, which predictions were clipped and which inputs lie
outside the box: the pipeline logs their shares on the verification trajectory as
``guard/fraction_clipped`` and ``guard/fraction_outside_box`` (per pose: any drive clipped, any
axis outside).
"""

from __future__ import annotations

from typing import Any, ClassVar, Self

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, clone

from ppps_bench.axes import DRIVE_WHAT, POSE_WHAT
from ppps_bench.checks import NON_NEGATIVE, as_batch, one_of

GUARD_MODES = ("clip", "project")


class Guard(RegressorMixin, BaseEstimator):
    """``model`` with its corrections bounded by what the training data support (module doc)."""

    label: ClassVar[str] = "guarded"
    _parameter_constraints: ClassVar[dict] = {
        "model": "no_validation",
        "mode": [one_of(*GUARD_MODES)],
        "margin": [NON_NEGATIVE],
    }

    def __init__(self, model: Any = None, mode: str = "clip", margin: float = 0.1) -> None:
        self.model = model
        self.mode = mode
        self.margin = margin

    def required_samples(self) -> int:
        needed = getattr(self.model, "required_samples", None)
        return int(needed()) if callable(needed) else 1

    def fit(self, X: Any, Y: Any) -> Self:
        """Fit the wrapped model, then record the widened target range and input box."""
        self._validate_params()
        Xa, _ = as_batch(X, "X (poses)", POSE_WHAT)
        Ya, _ = as_batch(Y, "Y (drive errors)", DRIVE_WHAT)
        self.model_ = clone(self.model) if isinstance(self.model, BaseEstimator) else self.model
        self.model_.fit(Xa, Ya)
        self.target_low_, self.target_high_ = _widen(Ya, self.margin)
        self.box_low_, self.box_high_ = _widen(Xa, self.margin)
        self.n_features_in_ = Xa.shape[1]
        return self

    def _inputs(self, X: np.ndarray) -> np.ndarray:
        if self.mode == "project":
            return np.clip(X, self.box_low_, self.box_high_)
        return X

    def predict(self, X: Any) -> np.ndarray:
        """The wrapped model's drive errors (N, 6) mm, clipped to the widened target range."""
        Xa, _ = as_batch(X, "X (poses)", POSE_WHAT)
        raw = np.asarray(self.model_.predict(self._inputs(Xa)), dtype=float)
        return np.clip(raw, self.target_low_, self.target_high_)

    def flags(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(clipped, outside)`` masks (N,): a drive was clipped; an axis left the box."""
        Xa, _ = as_batch(X, "X (poses)", POSE_WHAT)
        raw = np.asarray(self.model_.predict(self._inputs(Xa)), dtype=float)
        clipped = ((raw < self.target_low_) | (raw > self.target_high_)).any(axis=1)
        outside = ((Xa < self.box_low_) | (Xa > self.box_high_)).any(axis=1)
        return clipped, outside


def _widen(a: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    low, high = a.min(axis=0), a.max(axis=0)
    pad = margin * (high - low)
    return low - pad, high + pad
