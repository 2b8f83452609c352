"""Compensation models: each predicts the drive error Δd (N, 6) mm from poses (N, 6) [mm, deg].

:data:`MODELS` maps the config names to the classes; :func:`load_model` reloads any saved
model (``model.save(path)``) without knowing its class.
"""

from ppps_bench.models.base import Compensator
from ppps_bench.models.calibration import KinematicCalibration
from ppps_bench.models.gp import GPCompensator
from ppps_bench.models.metaheuristic_rbf import PSORBF, WOARBF, MetaheuristicRBF
from ppps_bench.models.mlp import MLPCompensator
from ppps_bench.models.persistence import load_model, save_model
from ppps_bench.models.poly import PolynomialRidge
from ppps_bench.models.rbf import RBFNetwork
from ppps_bench.models.reference import NoCompensation, Oracle

MODELS: dict[str, type] = {
    "rbf": RBFNetwork,
    "pso_rbf": PSORBF,
    "woa_rbf": WOARBF,
    "mlp": MLPCompensator,
    "gp": GPCompensator,
    "poly": PolynomialRidge,
    "kinematic_calibration": KinematicCalibration,
    "none": NoCompensation,
    "oracle": Oracle,
}

__all__ = [
    "MODELS",
    "PSORBF",
    "WOARBF",
    "Compensator",
    "GPCompensator",
    "KinematicCalibration",
    "MLPCompensator",
    "MetaheuristicRBF",
    "NoCompensation",
    "Oracle",
    "PolynomialRidge",
    "RBFNetwork",
    "load_model",
    "save_model",
]
