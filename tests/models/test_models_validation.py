"""Bad input: every model raises ValueError naming the argument at fault."""

import numpy as np
import pytest

from ppps_bench.models import (
    PSORBF,
    WOARBF,
    GPCompensator,
    KinematicCalibration,
    MLPCompensator,
    PolynomialRidge,
    RBFNetwork,
)
from synthetic import synthetic_dataset

FAST = {"population_size": 4, "max_iter": 2}
MODELS = [
    RBFNetwork(n_centers=4),
    WOARBF(n_centers=4, **FAST),
    PSORBF(n_centers=4, **FAST),
    MLPCompensator(hidden_layers=[4], max_epochs=2),
    GPCompensator(),
    PolynomialRidge(),
    KinematicCalibration(),
]
IDS = [type(m).__name__ for m in MODELS]


@pytest.fixture(scope="module")
def xy():
    X, Y, *_ = synthetic_dataset(n_train=30, n_test=1, seed=9)
    return X, Y


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_wrong_shapes_and_nan(model, xy):
    X, Y = xy
    with pytest.raises(ValueError, match=r"X \(poses\)"):
        model.fit(X[:, :5], Y)
    with pytest.raises(ValueError, match=r"Y \(drive errors\)"):
        model.fit(X, Y[:, :4])
    with pytest.raises(ValueError, match="same number of rows"):
        model.fit(X, Y[:-1])
    Xn = X.copy()
    Xn[3, 2] = np.nan
    with pytest.raises(ValueError, match=r"X \(poses\)\[3, 2\]"):
        model.fit(Xn, Y)
    Yn = Y.copy()
    Yn[5, 0] = np.inf
    with pytest.raises(ValueError, match=r"Y \(drive errors\)\[5, 0\]"):
        model.fit(X, Yn)
    fitted = model.fit(X, Y)
    with pytest.raises(ValueError, match=r"X \(poses\)"):
        fitted.predict(np.ones((3, 7)))
    with pytest.raises(ValueError, match=r"X \(poses\)\[0, 0\]"):
        fitted.predict(np.full((1, 6), np.nan))


@pytest.mark.parametrize("cls", [RBFNetwork, WOARBF, PSORBF])
def test_fewer_samples_than_centres(cls, xy):
    X, Y = xy
    kwargs = {} if cls is RBFNetwork else FAST
    with pytest.raises(ValueError, match="n_centers"):
        cls(n_centers=31, **kwargs).fit(X, Y)
    with pytest.raises(ValueError, match="n_centers"):
        cls(n_centers=0, **kwargs).fit(X, Y)


BAD = [
    (RBFNetwork, {"centers": "random"}, "centers"),
    (RBFNetwork, {"sigma": "silverman"}, "sigma"),
    (RBFNetwork, {"sigma": -1.0}, "sigma"),
    (RBFNetwork, {"ridge": 0.0}, "ridge"),
    (WOARBF, {"width": "per_dim"}, "width"),
    (WOARBF, {"fitness": "test"}, "fitness"),
    (WOARBF, {"validation_fraction": 1.0}, "validation_fraction"),
    (WOARBF, {"paper_literal": "yes"}, "paper_literal"),
    (WOARBF, {"paper_literal": True, "fitness": "validation"}, "paper_literal"),
    (WOARBF, {"population_size": 0}, "population_size"),
    (WOARBF, {"width_range": (2.0, 1.0)}, "width_range"),
    (WOARBF, {"optimizer_options": {"variant": "bogus"}}, "variant"),
    (PSORBF, {"max_iter": 0}, "max_iter"),
    (PSORBF, {"random_state": -1}, "random_state"),
    (MLPCompensator, {"activation": "sigmoidal"}, "activation"),
    (MLPCompensator, {"hidden_layers": [8, 0]}, "hidden_layers"),
    (MLPCompensator, {"hidden_layers": 8}, "hidden_layers"),
    (MLPCompensator, {"batch_size": 0}, "batch_size"),
    (MLPCompensator, {"learning_rate": 0.0}, "learning_rate"),
    (GPCompensator, {"kernel": "periodic"}, "kernel"),
    (GPCompensator, {"multi_output": "stacked"}, "multi_output"),
    (GPCompensator, {"length_scale_bounds": (1.0, 0.5)}, "length_scale_bounds"),
    (PolynomialRidge, {"degree": 4}, "degree"),
    (PolynomialRidge, {"alpha": -1.0}, "alpha"),
    (KinematicCalibration, {"rtol": 1.0}, "rtol"),
    (KinematicCalibration, {"mechanism": "paper"}, "mechanism"),
]


@pytest.mark.parametrize(
    ("cls", "kwargs", "name"), BAD, ids=[f"{c.__name__}-{n}" for c, _, n in BAD]
)
def test_unknown_or_bad_option_names_the_argument(cls, kwargs, name, xy):
    X, Y = xy
    base = FAST if cls in (WOARBF, PSORBF) else {}
    if cls in (RBFNetwork, WOARBF, PSORBF):
        base = {**base, "n_centers": 4}
    with pytest.raises(ValueError, match=name):
        cls(**{**base, **kwargs}).fit(X, Y)
