"""The scikit-learn contract: every model passes scikit-learn's estimator checks.

The generic regressors (and the guard around one) pass all of them. The pose models
(kinematic calibration, oracle, hybrid) declare ``input_tags.poses`` and fail, by design,
exactly the checks that fit them on other shapes; ``xfail_strict`` makes a listed check that
starts passing fail too. Settings are small so that the whole suite runs in seconds.
"""

import re

import pytest
from sklearn.utils.estimator_checks import (
    check_estimator,
    check_param_validation,
    parametrize_with_checks,
)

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
from ppps_bench.simulation import make_cell

SMALL = {"population_size": 6, "max_iter": 5, "width_range": (1.0, 10.0)}
ESTIMATORS = [
    # wide widths: the checks' regression data is near-linear in 10-D
    RBFNetwork(n_centers=10, sigma=5.0, n_init=1),
    RBFNetwork(n_centers=5, centers="greedy"),
    WOARBF(n_centers=5, **SMALL),
    WOARBF(n_centers=5, width="global", fitness="validation", **SMALL),
    PSORBF(n_centers=5, **SMALL),
    MLPCompensator(hidden_layers=[8], max_epochs=50),
    GPCompensator(max_opt_iter=5),
    PolynomialRidge(),
    NoCompensation(),
    Guard(RBFNetwork(n_centers=10, sigma=5.0, n_init=1)),
    Guard(PolynomialRidge(), mode="project"),
    KinematicCalibration(),
    Oracle(cell=make_cell("paper", 0)),
    HybridCompensator(KinematicCalibration(max_nfev=5), PolynomialRidge(degree=1)),
]

POSES_ONLY = (
    "needs poses X (N, 6) and drive errors Y (N, 6) (tag input_tags.poses); the check fits "
    "on another shape"
)
#: the checks that fit on data other than (N, 6) -> (N, 6)
SHAPE_CHECKS = (
    "check_dict_unchanged",
    "check_dont_overwrite_parameters",
    "check_dtype_object",
    "check_estimators_dtypes",
    "check_estimators_fit_returns_self",
    "check_estimators_nan_inf",
    "check_estimators_overwrite_params",
    "check_estimators_pickle",
    "check_f_contiguous_array_estimator",
    "check_fit2d_1feature",
    "check_fit2d_1sample",
    "check_fit2d_predict1d",
    "check_fit_check_is_fitted",
    "check_fit_idempotent",
    "check_fit_score_takes_y",
    "check_methods_sample_order_invariance",
    "check_methods_subset_invariance",
    "check_n_features_in",
    "check_n_features_in_after_fitting",
    "check_pipeline_consistency",
    "check_positive_only_tag_during_fit",
    "check_readonly_memmap_input",
    "check_regressor_data_not_an_array",
    "check_regressor_multioutput",
    "check_regressors_int",
    "check_regressors_no_decision_function",
    "check_regressors_train",
)


def expected_failed_checks(estimator):
    if estimator.__sklearn_tags__().input_tags.poses:
        return dict.fromkeys(SHAPE_CHECKS, POSES_ONLY)
    return {}


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@parametrize_with_checks(
    ESTIMATORS, expected_failed_checks=expected_failed_checks, xfail_strict=True
)
def test_scikit_learn_estimator_checks(estimator, check):
    try:
        check(estimator)
    except (AssertionError, ValueError) as exc:
        if not estimator.__sklearn_tags__().input_tags.poses:
            raise
        # an expected failure (strict xfail): report it without the traceback into
        # scikit-learn's checks, which pytest takes ~0.1 s to format each time
        raise AssertionError(f"{type(exc).__name__}: {exc}") from None


POSE_MESSAGE = re.compile(r"X \(poses\) must have shape \(N, 6\)|Y \(drive errors\) must have")


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.SkipTestWarning")
@pytest.mark.parametrize(
    "estimator",
    [e for e in ESTIMATORS if expected_failed_checks(e)],
    ids=lambda e: type(e).__name__,
)
def test_pose_models_fail_exactly_the_shape_checks_and_for_that_reason(estimator):
    results = check_estimator(estimator, on_fail=None)
    failed = [r for r in results if r["status"] == "failed"]
    assert {r["check_name"] for r in failed} == set(SHAPE_CHECKS)
    for r in failed:
        exc, chain = r["exception"], []
        while exc is not None:
            chain.append(str(exc))
            exc = exc.__cause__ or exc.__context__
        assert any(POSE_MESSAGE.search(text) for text in chain), (r["check_name"], chain)


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_parameter_validation_is_scikit_learns(estimator):
    # every parameter is declared, and a bad type or value of each is refused in fit with
    # scikit-learn's InvalidParameterError and wording
    check_param_validation(type(estimator).__name__, estimator)
