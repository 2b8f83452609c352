"""Physics first, learning on what is left: kinematic calibration plus a learned residual.

``HybridCompensator(calibration, residual)`` identifies the structural errors
(:class:`~ppps_bench.models.KinematicCalibration`), then fits ``residual`` (a GP by default)
to the drive error the identified mechanism does not explain::

    Δd_hat(P) = [IK_ê(P) - IK_nom(P)] + r_hat(P),   r_hat fitted to Δd_i - [IK_ê(P_i) - IK_nom(P_i)]

It is meant for error sources that no constant structural-error vector can express (the
compliant cell's pose-dependent column sink, thermal drift): where physics alone stops, the
benchmark shows whether learning on top helps, and by how much.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Self

import numpy as np
from sklearn.base import clone

from ppps_bench.checks import HasMethods
from ppps_bench.models._state import require
from ppps_bench.models.base import PoseCompensator, check_nested_state
from ppps_bench.models.calibration import KinematicCalibration
from ppps_bench.models.gp import GPCompensator


class HybridCompensator(PoseCompensator):
    """Kinematic calibration, then ``residual`` on its remaining drive error (module doc).

    Args:
        calibration: a :class:`~ppps_bench.models.KinematicCalibration` (``None``: its defaults
            on the paper mechanism).
        residual: any regressor of (N, 6) poses -> (N, 6) drive errors (``None``: a
            :class:`~ppps_bench.models.GPCompensator` with its defaults).

    Fitted: ``calibration_``, ``residual_``, ``residual_rms_`` (mm, what physics left on the
    training split). Poses only (tag ``input_tags.poses``), like the calibration.
    """

    label: ClassVar[str] = "hybrid (calibration + learned residual)"
    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "calibration": [KinematicCalibration, None],
        "residual": [HasMethods(["fit", "predict"]), None],
    }

    def __init__(self, calibration: Any = None, residual: Any = None) -> None:
        self.calibration = calibration
        self.residual = residual

    def _parts(self) -> tuple[Any, Any]:
        calibration = (
            KinematicCalibration() if self.calibration is None else clone(self.calibration)
        )
        residual = GPCompensator() if self.residual is None else clone(self.residual)
        return calibration, residual

    def required_samples(self) -> int:
        """The larger need of the two parts."""
        needs = [getattr(p, "required_samples", lambda: 1)() for p in self._parts()]
        return int(max(needs))

    def fit(self, X: Any, Y: Any) -> Self:
        """Calibrate on ``(X, Y)``, then fit the residual model on what calibration left."""
        self._validate_params()
        Xa, Ya = self._validated_training_data(X, Y)
        self.calibration_, self.residual_ = self._parts()
        self.calibration_.fit(Xa, Ya)
        left = Ya - self.calibration_.predict(Xa)
        self.residual_rms_ = float(np.sqrt(np.mean(left**2)))
        self.residual_.fit(Xa, left)
        return self

    def predict(self, X: Any) -> np.ndarray:
        """``IK_ê(X) - IK_nom(X) + r_hat(X)`` (N, 6) mm."""
        Xa = self._validated_input(X)
        return self.calibration_.predict(Xa) + self.residual_.predict(Xa)

    def _check_state(self, state: Mapping[str, Any]) -> None:
        self._check_n_features(state)
        require(state, ("calibration_", "residual_"))
        if not isinstance(state["calibration_"], KinematicCalibration):
            raise ValueError("calibration_ must be a fitted KinematicCalibration")
        check_nested_state(state, "calibration_")
        check_nested_state(state, "residual_")
