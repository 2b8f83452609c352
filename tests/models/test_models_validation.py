"""Bad input: every model raises ValueError naming what is wrong; minimum training sizes."""

import numpy as np
import pytest
from sklearn.utils._param_validation import InvalidParameterError

from ppps_bench.checks import ParameterError, check_params
from ppps_bench.models import (
    PSORBF,
    WOARBF,
    GPCompensator,
    Guard,
    HybridCompensator,
    KinematicCalibration,
    MLPCompensator,
    NoCompensation,
    Oracle,
    PolynomialRidge,
    RBFNetwork,
)
from ppps_bench.models._scaling import validation_split
from ppps_bench.models.rbf import greedy_centers
from ppps_bench.simulation import make_cell

from synthetic import synthetic_dataset

FAST = {"population_size": 4, "max_iter": 2}
GENERIC = [
    RBFNetwork(n_centers=4),
    WOARBF(n_centers=4, **FAST),
    PSORBF(n_centers=4, **FAST),
    MLPCompensator(hidden_layers=[4], max_epochs=2),
    GPCompensator(max_opt_iter=5),
    PolynomialRidge(),
    NoCompensation(),
    Guard(RBFNetwork(n_centers=4), mode="project"),
]
POSE_ONLY = [
    KinematicCalibration(),
    Oracle(cell=make_cell("paper", 0)),
    HybridCompensator(KinematicCalibration(max_nfev=5), PolynomialRidge(degree=1)),
    Guard(KinematicCalibration(max_nfev=5)),
]


def ids(models):
    return [type(m).__name__ for m in models]


@pytest.fixture(scope="module")
def xy():
    X, Y, *_ = synthetic_dataset(n_train=30, n_test=1, seed=9)
    return X, Y


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("model", GENERIC + POSE_ONLY, ids=ids(GENERIC + POSE_ONLY))
def test_rows_nan_and_feature_count_use_scikit_learns_checks(model, xy):
    X, Y = xy
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        model.fit(X, Y[:-1])
    Xn = X.copy()
    Xn[3, 2] = np.nan
    with pytest.raises(ValueError, match="Input X contains NaN"):
        model.fit(Xn, Y)
    Yn = Y.copy()
    Yn[5, 0] = np.inf
    with pytest.raises(ValueError, match="Input y contains infinity"):
        model.fit(X, Yn)
    fitted = model.fit(X, Y)
    with pytest.raises(ValueError, match=f"X has 7 features, but {type(model).__name__} is"):
        fitted.predict(np.ones((3, 7)))
    with pytest.raises(ValueError, match="Input X contains NaN"):
        fitted.predict(np.full((1, 6), np.nan))


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("model", GENERIC, ids=ids(GENERIC))
def test_generic_models_take_any_width_and_return_the_target_shape(model, xy):
    X, Y = xy
    assert model.fit(X[:, :5], Y[:, :4]).predict(X[:3, :5]).shape == (3, 4)
    assert model.n_features_in_ == 5
    assert model.fit(X, Y[:, 2]).predict(X[:3]).shape == (3,)
    assert model.fit(X, Y[:, 2:3]).predict(X[:3]).shape == (3, 1)


@pytest.mark.parametrize("model", POSE_ONLY, ids=ids(POSE_ONLY))
def test_pose_models_need_six_pose_columns_and_six_drives(model, xy):
    X, Y = xy
    assert model.__sklearn_tags__().input_tags.poses
    with pytest.raises(ValueError, match=r"X \(poses\) must have shape \(N, 6\).*\(30, 5\)"):
        model.fit(X[:, :5], Y)
    with pytest.raises(ValueError, match=r"Y \(drive errors\) must have shape \(N, 6\).*\(30, 4\)"):
        model.fit(X, Y[:, :4])
    with pytest.raises(ValueError, match=r"Y \(drive errors\)"):
        model.fit(X, Y[:, 0])


def test_the_pose_tag_alone_makes_a_generic_model_pose_only(xy):
    class PoseRidge(PolynomialRidge):
        def __sklearn_tags__(self):
            tags = super().__sklearn_tags__()
            tags.input_tags.poses = True
            return tags

    X, Y = xy
    PolynomialRidge().fit(X[:, :5], Y)
    with pytest.raises(ValueError, match=r"X \(poses\)"):
        PoseRidge().fit(X[:, :5], Y)


def test_oracle_needs_its_cell(xy):
    with pytest.raises(ValueError, match="Oracle needs the simulated cell"):
        Oracle().fit(*xy)


def test_wrappers_need_what_their_parts_need(xy):
    X, Y = xy
    guard = Guard(WOARBF(n_centers=9, fitness="validation", **FAST))
    assert guard.required_samples() == guard.model.required_samples() > 9
    hybrid = HybridCompensator(residual=RBFNetwork(n_centers=12, n_init=1))
    assert hybrid.required_samples() == 12
    assert fits(hybrid.set_params(calibration=KinematicCalibration(max_nfev=3)), X, Y, 12)
    assert not fits(hybrid, X, Y, 11)


#: (class, bad parameters, the name the error must carry, declared: a single-parameter
#: constraint that the pipeline's check_params sees before any fit)
BAD = [
    (RBFNetwork, {"centers": "random"}, "centers", True),
    (RBFNetwork, {"sigma": "silverman"}, "sigma", True),
    (RBFNetwork, {"sigma": -1.0}, "sigma", True),
    (RBFNetwork, {"ridge": 0.0}, "ridge", True),
    (RBFNetwork, {"n_centers": 0}, "n_centers", True),
    (WOARBF, {"width": "per_dim"}, "width", True),
    (WOARBF, {"fitness": "test"}, "fitness", True),
    (WOARBF, {"validation_fraction": 1.0}, "validation_fraction", True),
    (WOARBF, {"paper_literal": "yes"}, "paper_literal", True),
    (WOARBF, {"paper_literal": True, "fitness": "validation"}, "paper_literal", False),
    (WOARBF, {"population_size": 0}, "population_size", True),
    (WOARBF, {"tol": -1.0}, "tol", True),
    (WOARBF, {"width_range": (2.0, 1.0)}, "width_range", False),
    (WOARBF, {"width_range": 3.0}, "width_range", True),
    (WOARBF, {"optimizer_options": {"variant": "bogus"}}, r"optimizer_options\.variant", False),
    (WOARBF, {"optimizer_options": {"no_such_option": 1}}, "optimizer_options", False),
    (WOARBF, {"optimizer_options": "fast"}, "optimizer_options", True),
    (PSORBF, {"max_iter": 0}, "max_iter", True),
    (PSORBF, {"random_state": -1}, "random_state", True),
    (PSORBF, {"random_state": None}, "random_state", True),
    (MLPCompensator, {"activation": "sigmoidal"}, "activation", True),
    (MLPCompensator, {"hidden_layers": [8, 0]}, "hidden_layers", False),
    (MLPCompensator, {"hidden_layers": 8}, "hidden_layers", True),
    (MLPCompensator, {"batch_size": 0}, "batch_size", True),
    (MLPCompensator, {"learning_rate": 0.0}, "learning_rate", True),
    (MLPCompensator, {"early_stopping": 1}, "early_stopping", True),
    (GPCompensator, {"kernel": "periodic"}, "kernel", True),
    (GPCompensator, {"multi_output": "stacked"}, "multi_output", True),
    (GPCompensator, {"length_scale_bounds": (1.0, 0.5)}, "length_scale_bounds", False),
    (GPCompensator, {"n_restarts_optimizer": -1}, "n_restarts_optimizer", True),
    (PolynomialRidge, {"degree": 4}, "degree", True),
    (PolynomialRidge, {"alpha": -1.0}, "alpha", True),
    (KinematicCalibration, {"rtol": 1.0}, "rtol", True),
    (KinematicCalibration, {"tol": 0.0}, "tol", True),
    (KinematicCalibration, {"mechanism": "paper"}, "mechanism", True),
    (Oracle, {"cell": "paper"}, "cell", True),
    (Guard, {"mode": "both"}, "mode", True),
    (Guard, {"margin": -0.1}, "margin", True),
    (Guard, {"model": "woa_rbf"}, "model", True),
    (Guard, {"model": None}, "model", False),
    (HybridCompensator, {"calibration": PolynomialRidge()}, "calibration", True),
    (HybridCompensator, {"residual": 3}, "residual", True),
]


def base_params(cls):
    if cls is Guard:
        return {"model": PolynomialRidge()}
    base = dict(FAST) if cls in (WOARBF, PSORBF) else {}
    if cls in (RBFNetwork, WOARBF, PSORBF):
        base["n_centers"] = 4
    return base


@pytest.mark.parametrize(
    ("cls", "kwargs", "name", "declared"), BAD, ids=[f"{c.__name__}-{n}" for c, _, n, _ in BAD]
)
def test_bad_option_names_the_argument(cls, kwargs, name, declared, xy):
    model = cls(**{**base_params(cls), **kwargs})
    assert all(getattr(model, k) is v for k, v in kwargs.items())  # stored unchanged
    with pytest.raises(ValueError, match=name) as info:
        model.fit(*xy)
    params = model.get_params(deep=False)
    if declared:
        # scikit-learn's own _validate_params refuses it with its wording, and the pipeline's
        # check of the same declaration refuses it before any fit
        assert isinstance(info.value, InvalidParameterError)
        assert str(info.value).startswith(f"The '{name}' parameter of {cls.__name__} must be")
        with pytest.raises(ParameterError, match=rf"{cls.__name__}\.{name} must be"):
            check_params(cls.__name__, cls._parameter_constraints, params)
    else:  # a combination, a pair, list items or optimizer options: checked in fit
        check_params(cls.__name__, cls._parameter_constraints, params)


# ---- minimum training sizes --------------------------------------------------------------


def fits(model, X, Y, n):
    """Whether ``model`` fits on the first ``n`` samples; a refusal must name n_samples."""
    try:
        model.fit(X[:n], Y[:n])
    except ValueError as exc:
        assert f"n_samples={n}" in str(exc)
        return False
    return True


@pytest.mark.parametrize(
    "model",
    [
        RBFNetwork(n_centers=7, n_init=1),
        RBFNetwork(n_centers=7, centers="greedy"),
        WOARBF(n_centers=7, **FAST),
        PSORBF(n_centers=5, **FAST),
    ],
    ids=["rbf-kmeans", "rbf-greedy", "woa", "pso"],
)
def test_rbf_models_need_n_centers_samples(model, xy):
    X, Y = xy
    n = model.required_samples()
    assert n == model.n_centers + (getattr(model, "centers", None) == "greedy")
    assert fits(model, X, Y, n)
    assert not fits(model, X, Y, n - 1)
    with pytest.raises(ValueError, match=f"n_centers={model.n_centers}"):
        model.fit(X[:3], Y[:3])


def test_greedy_centres_cannot_use_every_training_point():
    # n points orthogonalized against the bias column leave n - 1 independent units, so
    # the one extra sample that required_samples asks for is needed, whatever the data
    X, Y, *_ = synthetic_dataset(n_train=6, n_test=1, seed=2)
    Z = (X - X.mean(0)) / X.std(0)
    with pytest.raises(ValueError, match="only 5 linearly independent units"):
        greedy_centers(Z, Y, 6, 1.0)
    assert greedy_centers(Z, Y, 5, 1.0).shape == (5, 6)


@pytest.mark.parametrize(("fraction", "k"), [(0.2, 7), (0.5, 4), (0.05, 10), (0.9, 2)])
def test_validation_fitness_needs_n_centers_in_the_inner_fit_split(fraction, k, xy):
    X, Y = xy
    model = WOARBF(n_centers=k, fitness="validation", validation_fraction=fraction, **FAST)
    n = model.required_samples()
    # the minimum is tight: n samples leave k to fit the weights on, n - 1 leave fewer
    assert len(validation_split(n, fraction, 0)[0]) >= k
    assert len(validation_split(n - 1, fraction, 0)[0]) < k
    assert n > k
    assert fits(model, X, Y, n)
    assert not fits(model, X, Y, n - 1)


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_mlp_with_early_stopping_needs_a_training_sample_after_the_split(fraction, xy):
    X, Y = xy
    model = MLPCompensator(hidden_layers=[2], max_epochs=1, validation_fraction=fraction)
    n = model.required_samples()
    assert fits(model, X, Y, n)
    with pytest.raises(ValueError, match="leaves no samples"):
        validation_split(n - 1, fraction, 0)
    assert not fits(model, X, Y, n - 1)
    model.set_params(early_stopping=False)
    assert model.required_samples() == 1
    assert fits(model, X, Y, 1)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize(
    "model",
    [GPCompensator(max_opt_iter=5), PolynomialRidge(), KinematicCalibration(), NoCompensation()],
    ids=["gp", "poly", "calibration", "none"],
)
def test_models_without_a_minimum_fit_one_sample(model, xy):
    assert model.required_samples() == 1
    assert fits(model, *xy, 1)
