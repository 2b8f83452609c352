"""RBF algebra: batched population fitness vs. an independent one-network computation."""

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from ppps_bench.models import PSORBF, WOARBF, RBFNetwork
from ppps_bench.models.metaheuristic_rbf import SearchLayout, population_fitness
from ppps_bench.progress import reporting

from synthetic import synthetic_dataset

K, D, M = 6, 6, 6
RIDGE = 1e-8


def single_network_mse(z_fit, u_fit, centers, sigma, z_eval=None, u_eval=None, weights=None):
    """One network, written out from Eq. 12 and the documented ridge rule."""
    sigma = np.broadcast_to(sigma, (centers.shape[0],))

    def design(z):
        phi = np.exp(-cdist(z, centers, "sqeuclidean") / (2.0 * sigma**2))
        return np.hstack([phi, np.ones((len(z), 1))])

    phi = design(z_fit)
    if weights is None:
        gram = phi.T @ phi
        lam = RIDGE * np.mean(np.diag(gram))
        weights = np.linalg.solve(gram + lam * np.eye(len(gram)), phi.T @ u_fit)
    if z_eval is None:
        z_eval, u_eval = z_fit, u_fit
    return np.mean((design(z_eval) @ weights - u_eval) ** 2)


def random_population(rng, layout, Z, pop=7):
    lo, hi = layout.bounds(Z, (0.1, 10.0), 3.0)
    return lo + rng.random((pop, layout.size)) * (hi - lo)


def unpack(x, per_unit, literal):
    """Decode one search vector by hand: K x 6 centres, log widths, then (K+1) x 6 weights."""
    centers = x[: K * D].reshape(K, D)
    nw = K if per_unit else 1
    sigma = np.exp(x[K * D : K * D + nw])
    weights = x[K * D + nw :].reshape(K + 1, M) if literal else None
    return centers, sigma, weights


@pytest.mark.parametrize("per_unit", [True, False])
@pytest.mark.parametrize("literal", [False, True])
def test_batched_fitness_equals_one_network_at_a_time(standardized, per_unit, literal):
    Z, U = standardized
    layout = SearchLayout(K, D, M, per_unit, literal)
    assert layout.size == K * D + (K if per_unit else 1) + (M * (K + 1) if literal else 0)
    x = random_population(np.random.default_rng(0), layout, Z)
    batched = population_fitness(x, layout, Z, U, RIDGE)
    assert batched.shape == (len(x),)
    single = [
        single_network_mse(
            Z, U, *unpack(xi, per_unit, literal)[:2], weights=unpack(xi, per_unit, literal)[2]
        )
        for xi in x
    ]
    np.testing.assert_allclose(batched, single, rtol=1e-9, atol=1e-14)


def test_batched_validation_fitness_equals_one_network(standardized):
    Z, U = standardized
    layout = SearchLayout(K, D, M, True, False)
    x = random_population(np.random.default_rng(1), layout, Z)
    fit, ev = slice(0, 90), slice(90, None)
    batched = population_fitness(x, layout, Z[fit], U[fit], RIDGE, Z[ev], U[ev])
    single = [
        single_network_mse(Z[fit], U[fit], *unpack(xi, True, False)[:2], Z[ev], U[ev]) for xi in x
    ]
    np.testing.assert_allclose(batched, single, rtol=1e-9, atol=1e-14)


def test_far_units_do_not_produce_nan(standardized):
    Z, U = standardized
    layout = SearchLayout(K, D, M, True, False)
    x = random_population(np.random.default_rng(2), layout, Z)
    x[:, K * D :] = np.log(1e-3)  # tiny widths: every unit ~0 away from its centre
    assert np.all(np.isfinite(population_fitness(x, layout, Z, U, RIDGE)))


@pytest.mark.parametrize("cls", [WOARBF, PSORBF])
def test_fit_keeps_convergence_and_optimizer_result(cls):
    X, Y, *_ = synthetic_dataset(n_train=150, n_test=1, seed=4)
    calls = []
    with reporting(lambda i, n, best: calls.append((i, n, best))):
        model = cls(n_centers=K, population_size=10, max_iter=15, tol=None).fit(X, Y)
    assert model.convergence_.shape == (15,)
    assert np.all(np.diff(model.convergence_) <= 0)  # best-so-far never worsens
    assert model.best_fitness_ == model.convergence_[-1]
    assert model.n_evals_ == 150 and model.n_iter_ == 15
    assert model.stopped_reason_ == "max_iter"
    assert model.search_dim_ == K * 6 + K
    assert [c[0] for c in calls] == list(range(1, 16))
    # the final weights are the ridge solution of the best centres and widths: the reported
    # best fitness is that network's training MSE in standardized units
    Z = model.x_scaler_.transform(X)
    U = model.y_scaler_.transform(Y)
    assert np.isclose(
        single_network_mse(Z, U, model.centers_, model.sigma_), model.best_fitness_, rtol=1e-9
    )


def test_tol_stops_early():
    X, Y, *_ = synthetic_dataset(n_train=150, n_test=1, seed=4)
    model = WOARBF(n_centers=K, population_size=10, max_iter=50, tol=10.0).fit(X, Y)
    assert model.stopped_reason_ == "tol" and model.n_iter_ == 1


def test_paper_literal_searches_the_weights():
    X, Y, *_ = synthetic_dataset(n_train=100, n_test=1, seed=5)
    model = WOARBF(
        n_centers=4, width="global", paper_literal=True, population_size=10, max_iter=10
    ).fit(X, Y)
    assert model.search_dim_ == 4 * 6 + 1 + 6 * 5
    assert np.all(np.abs(model.weights_) <= model.weight_bound)
    Z, U = model.x_scaler_.transform(X), model.y_scaler_.transform(Y)
    mse = single_network_mse(Z, U, model.centers_, model.sigma_, weights=model.weights_)
    assert np.isclose(mse, model.best_fitness_, rtol=1e-9)


def test_optimized_rbf_beats_the_unoptimized_one_on_training_mse():
    X, Y, *_ = synthetic_dataset(n_train=200, n_test=1, seed=6)
    base = RBFNetwork(n_centers=K).fit(X, Y)
    Z, U = base.x_scaler_.transform(X), base.y_scaler_.transform(Y)
    base_mse = single_network_mse(Z, U, base.centers_, base.sigma_)
    woa = WOARBF(n_centers=K, population_size=10, max_iter=20).fit(X, Y)
    assert woa.best_fitness_ < base_mse


def test_rbf_haykin_width_and_greedy_centres_are_training_points():
    X, Y, *_ = synthetic_dataset(n_train=80, n_test=1, seed=7)
    km = RBFNetwork(n_centers=5).fit(X, Y)
    d_max = cdist(km.centers_, km.centers_).max()
    np.testing.assert_allclose(km.sigma_, d_max / np.sqrt(2 * 5))
    greedy = RBFNetwork(n_centers=5, centers="greedy").fit(X, Y)
    Z = greedy.x_scaler_.transform(X)
    assert cdist(greedy.centers_, Z).min(axis=1).max() == 0.0
    assert len({tuple(c) for c in greedy.centers_}) == 5
