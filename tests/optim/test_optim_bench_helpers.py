"""The benchmark's problems, evaluation tracker and batched RBF fitness (not the benchmark)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[2] / "experiments" / "bench_optimizers.py"
spec = importlib.util.spec_from_file_location("bench_optimizers", PATH)
bench = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = bench  # dataclasses look the module up
spec.loader.exec_module(bench)


@pytest.mark.parametrize("func", list(bench.FUNCTIONS))
@pytest.mark.parametrize("shifted", [False, True])
def test_optimum_is_zero_at_the_shift(func, shifted):
    p = bench.Problem(func, shifted, seed=3, dim=7)
    f, o = p.make(), p.shift()
    lo, hi = p.bounds()
    assert np.all(o >= lo) and np.all(o <= hi)
    assert f(o[None])[0] == pytest.approx(0.0, abs=1e-12)
    X = np.random.default_rng(0).uniform(lo, hi, (20, 7))
    assert np.all(f(X) > 0)


def test_shift_range_and_seed_dependence():
    a = bench.Problem("sphere", True, 0, 2000).shift()
    b = bench.Problem("sphere", True, 1, 2000).shift()
    assert np.max(np.abs(a)) <= 80.0 and np.max(np.abs(a)) > 75.0  # U(-0.4 w, 0.4 w), w = 200
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(bench.Problem("sphere", False, 0, 5).shift(), np.zeros(5))


def test_tracker_counts_and_caps_the_budget():
    tr = bench.Tracker(lambda X: np.sum(X, axis=1), budget=5)
    tr.batch(np.array([[3.0], [1.0], [2.0]]))
    tr.point(np.array([0.5]))
    tr.batch(np.array([[-1.0], [-9.0]]))
    assert tr.n == 6
    np.testing.assert_array_equal(tr.best, [3.0, 1.0, 1.0, 0.5, -1.0])


def test_rbf_fitness_is_the_library_fitness_and_matches_a_per_candidate_loop():
    from ppps_bench.models.metaheuristic_rbf import WOARBF

    k, n = 3, 40
    f, lo, hi = bench.rbf_fitness(seed=5, n=n, hidden=k)
    rng = np.random.default_rng(5)
    X = rng.uniform(-1.0, 1.0, (n, 6))
    Y = np.sin(X @ rng.normal(size=(6, 6))) @ rng.normal(size=(6, 6)) * 0.1
    Y += 0.001 * rng.normal(size=Y.shape)
    Z, U = (X - X.mean(0)) / X.std(0), (Y - Y.mean(0)) / Y.std(0)
    model = WOARBF(n_centers=k)
    assert model.width == "per_unit" and not model.paper_literal
    assert lo.size == hi.size == 6 * k + k  # centres, then one log width per unit
    np.testing.assert_allclose(lo[: 6 * k], np.tile(Z.min(0), k))
    np.testing.assert_allclose(hi[: 6 * k], np.tile(Z.max(0), k))
    P = np.random.default_rng(1).uniform(lo, hi, (4, lo.size))
    want = []
    for p in P:  # Eq. 12 with a bias unit, relative ridge, Eq. 19 MSE
        C, s = p[: 6 * k].reshape(k, 6), np.exp(p[6 * k :])
        phi = np.exp(-np.sum((Z[:, None] - C[None]) ** 2, axis=2) / (2 * s**2))
        phi = np.c_[phi, np.ones(n)]
        gram = phi.T @ phi
        lam = model.ridge * np.trace(gram) / (k + 1)
        w = np.linalg.solve(gram + lam * np.eye(k + 1), phi.T @ U)
        want.append(np.mean((phi @ w - U) ** 2))
    np.testing.assert_allclose(f(P), want, rtol=1e-9)


def test_rbf_fitness_calls_the_library(monkeypatch):
    import ppps_bench.models.metaheuristic_rbf as mrbf

    built, calls = [], []
    init, call = mrbf.PopulationFitness.__init__, mrbf.PopulationFitness.__call__

    def spy_init(self, layout, *args, **kwargs):
        built.append(layout)
        init(self, layout, *args, **kwargs)

    def spy_call(self, positions):
        calls.append(positions.shape)
        return call(self, positions)

    monkeypatch.setattr(mrbf.PopulationFitness, "__init__", spy_init)
    monkeypatch.setattr(mrbf.PopulationFitness, "__call__", spy_call)
    f, lo, hi = bench.rbf_fitness(seed=0, n=30, hidden=2)
    for _ in range(2):
        f(np.random.default_rng(0).uniform(lo, hi, (3, lo.size)))
    assert len(built) == 1 and isinstance(built[0], mrbf.SearchLayout)  # built once
    assert calls == [(3, lo.size)] * 2


def test_run_one_uses_exactly_the_budget_and_records_checkpoints():
    r = bench.run_one("WOA (ours)", bench.Problem("rastrigin", True, 0, 5), 500, (137,))
    assert r["curve_evals"][-1] == 500 and 137 in r["curve_evals"]
    assert r["curve"][-1] == min(r["curve"]) == float(f"{r['final']:.6g}")
    assert np.all(np.diff(r["curve"]) <= 0)
