"""The extrapolation guard: corrections bounded by the training targets, inputs by their box."""

import numpy as np
import pytest

from ppps_bench.models import Guard, NoCompensation, PolynomialRidge


class Scaled:
    """A plug-in that predicts ``k * X`` and records what it was asked."""

    def __init__(self, k: float) -> None:
        self.k, self.seen = k, []

    def fit(self, X, Y):
        return self

    def predict(self, X):
        self.seen.append(np.array(X))
        return self.k * np.asarray(X)


@pytest.fixture
def data():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.0, 1.0, (50, 6))
    Y = 1.0 + rng.uniform(0.0, 1.0, (50, 6))  # every target in [1, 2]: 0 is outside their range
    return X, Y


def test_clip_bounds_are_the_widened_target_range_and_zero(data):
    X, Y = data
    g = Guard(Scaled(100.0), margin=0.1).fit(X, Y)
    width = Y.max(0) - Y.min(0)
    np.testing.assert_array_equal(g.target_high_, Y.max(0) + 0.1 * width)
    np.testing.assert_array_equal(g.target_low_, np.zeros(6))  # min(0, 1 - 0.1 w) = 0
    X = np.vstack([X, np.full((1, 6), 0.005)])  # the last row's raw 0.5 is within range
    raw = 100.0 * X
    np.testing.assert_array_equal(g.predict(X), np.clip(raw, 0.0, g.target_high_))
    clipped, outside = g.flags(X)
    np.testing.assert_array_equal(clipped, (np.clip(raw, 0.0, g.target_high_) != raw).any(axis=1))
    assert clipped[:-1].all() and not clipped[-1]
    assert not outside.any()


def test_no_correction_is_never_turned_into_one(data):
    """A model that predicts 0 stays at 0 under the guard, even where every target is > 0."""
    X, Y = data
    g = Guard(NoCompensation()).fit(X, Y)
    np.testing.assert_array_equal(g.predict(X), np.zeros_like(Y))
    assert not g.flags(X)[0].any()


def test_inside_the_range_predictions_pass_unchanged(data):
    X, Y = data
    inner = PolynomialRidge(degree=1).fit(X, Y)
    g = Guard(PolynomialRidge(degree=1)).fit(X, Y)
    np.testing.assert_array_equal(g.predict(X), inner.predict(X))  # linear fit stays in range


def test_project_moves_inputs_onto_the_widened_box(data):
    X, Y = data
    far = np.full((1, 6), 5.0)
    model = Scaled(1.0)
    g = Guard(model, mode="project", margin=0.1).fit(X, Y)
    g.predict(far)
    seen = model.seen[-1]
    np.testing.assert_array_equal(seen[0], g.box_high_)
    np.testing.assert_allclose(g.box_high_, X.max(0) + 0.1 * (X.max(0) - X.min(0)))
    assert g.flags(far)[1].all()
    clip_only = Guard(Scaled(1.0), mode="clip").fit(X, Y)
    clip_only.predict(far)
    np.testing.assert_array_equal(clip_only.model_.seen[-1], far)  # clip never moves inputs
