"""The declared parameters of the model classes, loadable without scikit-learn or torch.

Each class reads its ``_parameter_constraints`` from :data:`PARAMETERS` (and adds the ones
that name a class, such as a mechanism), so the CLI can refuse a bad ``model.*`` or
``guard.*`` value from the command line before it imports the model's libraries (seconds).
The option lists and bounds the declarations use live here too.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import Any

import numpy as np

from ppps_bench.checks import (
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_INT,
    SEED,
    SEED64,
    HasMethods,
    Interval,
    one_of,
)

#: how an RBF network picks its centres
CENTER_METHODS = ("kmeans", "greedy")
#: one width for every RBF unit, or one per unit
WIDTH_MODES = ("global", "per_unit")
#: what a metaheuristic RBF minimizes: training error, or error on an inner validation split
FITNESS_MODES = ("train", "validation")
#: GP kernels, and whether outputs share one
KERNELS = ("rbf", "matern", "linear+rbf")
MULTI_OUTPUT = ("shared", "per_output")
#: the MLP's hidden activations (their torch classes: ``ppps_bench.models.mlp.ACTIVATIONS``)
ACTIVATION_NAMES = ("tanh", "relu", "gelu", "silu")
#: the largest Adam learning rate: a step of at most this many standard deviations per weight
#: and epoch keeps every weight finite over any epoch count (1e300 overflows at once)
MAX_LEARNING_RATE = 10.0
#: the largest weight decay (an L2 pull of this weight against standardized targets)
MAX_WEIGHT_DECAY = 1e3
#: the extrapolation guard's modes (``off`` is no guard at all)
GUARD_MODES = ("clip", "project")
#: kinematic calibration: the optional terms beside the 72 structural errors (in parameter
#: order), the residual weighting and the loss (``scipy.optimize.least_squares``)
CALIBRATION_TERMS = ("registration", "thermal", "compliance")
#: ``terms`` / ``context`` that the pipeline resolves from what the data record
#: (``ppps_bench.pipeline.experiment.resolve_auto_context``)
AUTO = "auto"
CALIBRATION_WEIGHTINGS = ("auto", "none", "tracker")
CALIBRATION_LOSSES = ("linear", "soft_l1", "huber")

_METAHEURISTIC_RBF = {
    "n_centers": [POSITIVE_INT],
    "width": [one_of(*WIDTH_MODES)],
    "fitness": [one_of(*FITNESS_MODES)],
    "validation_fraction": [FRACTION],
    "paper_literal": ["boolean"],
    "population_size": [POSITIVE_INT],
    "max_iter": [POSITIVE_INT],
    "tol": [NON_NEGATIVE, None],
    "ridge": [POSITIVE],
    "width_range": ["array-like"],  # a pair (low, high), 0 < low < high: checked in fit
    "weight_bound": [POSITIVE],
    "optimizer_options": [dict, None],
    "random_state": [SEED],
}

#: class name -> its declared parameters (those that name no class)
PARAMETERS: dict[str, dict[str, list[Any]]] = {
    "RBFNetwork": {
        "n_centers": [POSITIVE_INT],
        "centers": [one_of(*CENTER_METHODS)],
        "sigma": [one_of("haykin"), POSITIVE],
        "ridge": [POSITIVE],
        "n_init": [POSITIVE_INT],
        "random_state": [SEED],
    },
    "MetaheuristicRBF": _METAHEURISTIC_RBF,
    "PSORBF": _METAHEURISTIC_RBF,
    "WOARBF": _METAHEURISTIC_RBF,
    "GPCompensator": {
        "kernel": [one_of(*KERNELS)],
        "nu": [POSITIVE],
        "multi_output": [one_of(*MULTI_OUTPUT)],
        "length_scale_bounds": ["array-like"],  # pairs (low, high), 0 < low < high: in fit
        "noise_level": [POSITIVE],
        "noise_bounds": ["array-like"],
        "n_restarts_optimizer": [Interval(Integral, 0, None, closed="left")],
        "max_opt_iter": [POSITIVE_INT],
        "max_hyper_samples": [POSITIVE_INT, None],
        "random_state": [SEED],
    },
    "MLPCompensator": {
        "hidden_layers": ["array-like"],  # of ints >= 1: checked in fit
        "activation": [one_of(*ACTIVATION_NAMES)],
        "learning_rate": [Interval(Real, 0, MAX_LEARNING_RATE, closed="right")],
        "weight_decay": [Interval(Real, 0, MAX_WEIGHT_DECAY, closed="both")],
        "max_epochs": [POSITIVE_INT],
        "batch_size": [POSITIVE_INT, None],
        "early_stopping": ["boolean"],
        "validation_fraction": [FRACTION],
        "patience": [POSITIVE_INT],
        "random_state": [SEED64],  # torch's manual_seed takes 64 bits
    },
    "PolynomialRidge": {
        "degree": [Interval(Integral, 1, 3, closed="both")],
        "alpha": [NON_NEGATIVE],
    },
    "KinematicCalibration": {
        "rtol": [FRACTION],
        "max_nfev": [POSITIVE_INT],
        "tol": [Interval(Real, float(np.finfo(float).eps), None, closed="left")],
        "terms": ["array-like", one_of(AUTO)],  # a subset of CALIBRATION_TERMS: checked in fit
        "weighting": [one_of(*CALIBRATION_WEIGHTINGS)],
        "tracker": [HasMethods(["sigma_mm", "target_points"]), None],  # a LaserTracker
        "loss": [one_of(*CALIBRATION_LOSSES)],
        "f_scale": [POSITIVE],
    },
    "HybridCompensator": {
        "context": ["array-like", one_of(AUTO)],  # distinct context column names: checked in fit
    },
    "Guard": {
        "model": [HasMethods(["fit", "predict"]), None],
        "mode": [one_of(*GUARD_MODES)],
        "margin": [NON_NEGATIVE],
    },
    "NoCompensation": {},
}


def declared(target: str) -> dict[str, list[Any]]:
    """The declared parameters of the class at dotted path ``target`` (``{}`` if unknown)."""
    return PARAMETERS.get(str(target).rsplit(".", 1)[-1], {}) if target else {}
