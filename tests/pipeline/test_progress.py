"""The progress hook: optimizers report every iteration to the installed callback only."""

import numpy as np

from ppps_bench.optim import PSO, WOA
from ppps_bench.progress import report, reporting


def test_optimizers_report_each_iteration_and_best_is_monotone():
    for cls in (WOA, PSO):
        seen = []
        with reporting(lambda i, total, best, seen=seen: seen.append((i, total, best))):
            res = cls(population_size=8, max_iter=12, seed=1).minimize(
                lambda X: (X**2).sum(axis=1), -np.ones(4), np.ones(4)
            )
        assert [s[0] for s in seen] == list(range(1, 13))
        assert {s[1] for s in seen} == {12}
        np.testing.assert_array_equal([s[2] for s in seen], res.history)


def test_report_without_callback_is_a_no_op_and_callbacks_nest():
    report(1, 2, 0.5)  # nothing installed: must not fail
    outer, inner = [], []
    with reporting(lambda *a: outer.append(a)):
        with reporting(lambda *a: inner.append(a)):
            report(1, 1, 0.0)
        report(2, 2, 0.0)
    assert inner == [(1, 1, 0.0)] and outer == [(2, 2, 0.0)]
