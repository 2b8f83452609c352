"""Shared data of the model tests."""

import pytest

from synthetic import synthetic_dataset


@pytest.fixture(scope="module")
def standardized():
    """120 synthetic training samples, standardized per column: ``(Z, U)``."""
    X, Y, *_ = synthetic_dataset(n_train=120, n_test=1, seed=3)
    Z = (X - X.mean(0)) / X.std(0)
    U = (Y - Y.mean(0)) / Y.std(0)
    return Z, U
