"""The exchange never worsens its criterion; designs beat a uniform subset; the order."""

import numpy as np
import pytest

from ppps_bench.design import (
    CRITERIA,
    candidate_information,
    design_criteria,
    region_weight,
    safe_order,
    select,
)
from ppps_bench.design.exchange import OBJECTIVES, RIDGE, _Objective
from ppps_bench.design.order import _nearest_neighbour, _two_opt
from ppps_bench.simulation.tracker import LaserTracker

from synthetic import reachable_candidates


@pytest.fixture(scope="module")
def case():
    mech, cands, region = reachable_candidates(5, 300, 100)
    info = candidate_information(mech, LaserTracker(), cands)
    return mech, cands, info, region_weight(mech, info, region)


@pytest.mark.parametrize("criterion", sorted(OBJECTIVES))
def test_exchange_never_worsens_its_criterion(case, criterion):
    _, _, info, C = case
    d = select(info, 20, criterion, np.random.default_rng(0), C=C)
    key, larger = OBJECTIVES[criterion]
    steps = np.diff(d.history) if larger else -np.diff(d.history)
    assert d.history.size >= 1 and np.all(steps > 0)
    greedy = np.diff(d.greedy_history) if larger else -np.diff(d.greedy_history)
    assert np.all(greedy >= 0)  # adding a pose never loses information
    assert np.unique(d.indices).size == 20
    got = design_criteria(info, d.indices, C)[key]
    assert got == pytest.approx(d.value, rel=1e-9)
    uniform = design_criteria(
        info, select(info, 20, "uniform", np.random.default_rng(0)).indices, C
    )
    assert (got > uniform[key]) if larger else (got < uniform[key])


def test_exchange_improves_on_the_greedy_start(case):
    _, _, info, C = case
    d = select(info, 20, "d_optimal", np.random.default_rng(0), C=C)
    none = select(info, 20, "d_optimal", np.random.default_rng(0), C=C, max_exchanges=0)
    assert none.exchanges == 0 and d.exchanges >= 1
    assert d.value > none.value


def test_a_seed_fixes_the_design(case):
    _, _, info, C = case
    a = select(info, 15, "a_optimal", np.random.default_rng(1), C=C)
    b = select(info, 15, "a_optimal", np.random.default_rng(1), C=C)
    np.testing.assert_array_equal(a.indices, b.indices)


def test_repeats_only_with_replace(case):
    _, _, info, _ = case
    d = select(info, 400, "d_optimal", np.random.default_rng(0), replace=True)
    assert d.indices.size == 400 and np.unique(d.indices).size < 300
    with pytest.raises(ValueError, match="n must be an int in"):
        select(info, 400, "d_optimal", np.random.default_rng(0))


def test_bad_arguments(case):
    _, _, info, _ = case
    with pytest.raises(ValueError, match="criterion must be one of"):
        select(info, 5, "g_optimal", np.random.default_rng(0))
    with pytest.raises(ValueError, match="i_optimal needs"):
        select(info, 5, "i_optimal", np.random.default_rng(0))
    assert "uniform" in CRITERIA


def test_order_visits_every_pose_once_from_home(case):
    mech, cands, _, _ = case
    poses = cands[:40]
    route = safe_order(mech, poses)
    assert sorted(route.order.tolist()) == list(range(40))
    q = mech.inverse_kinematics(np.vstack([mech.geometry.home_pose, poses[route.order]]), "off")
    length = np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1))
    assert route.length_mm == pytest.approx(length, rel=1e-9)
    assert route.length_mm <= route.nearest_neighbour_mm + 1e-9
    assert route.legs_outside == 0
    cheb = safe_order(mech, poses, metric="chebyshev")
    assert sorted(cheb.order.tolist()) == list(range(40))


def test_two_opt_leaves_no_improving_reversal():
    """Points in a plane: after 2-opt, no reversal of a segment (home fixed) shortens the open
    path, checked move by move; and it beats the nearest-neighbour path it starts from."""
    pts = np.random.default_rng(2).uniform(0, 100, (25, 2))
    D = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    nn = _nearest_neighbour(D)
    path = _two_opt(D, nn, 10_000)
    assert path[0] == 0 and sorted(path.tolist()) == list(range(25))

    def length(p):
        return D[p[:-1], p[1:]].sum()

    assert length(path) < length(nn)
    for i in range(1, 25):
        for j in range(i + 1, 25):
            trial = path.copy()
            trial[i : j + 1] = trial[i : j + 1][::-1]
            assert length(trial) >= length(path) - 1e-9


def test_order_refuses_a_pose_outside_the_limits(case):
    mech, cands, _, _ = case
    bad = cands[:5].copy()
    bad[2, 0] = 5000.0
    with pytest.raises(ValueError, match="outside the travel or ball-hinge"):
        safe_order(mech, bad)


@pytest.mark.parametrize("criterion", ["d_optimal", "a_optimal", "i_optimal"])
def test_fast_greedy_equals_the_full_greedy(case, criterion):
    """The lazy D pick (submodularity) and the rank-6-updated A/I scores (past a rebuild)
    choose the same poses as evaluating every candidate from scratch at every step."""
    _, _, info, C = case
    n = 70
    fast = select(info, n, criterion, np.random.default_rng(4), C=C, max_exchanges=0)
    perm = np.random.default_rng(4).permutation(info.n)
    t = np.sqrt(info.n) / info.singular_values
    A = info.blocks[perm] * t
    obj = _Objective(criterion, C, 32, t)
    M, free, picks = RIDGE * np.eye(info.rank), np.ones(info.n, bool), []
    for _ in range(n):
        idx = np.flatnonzero(free)
        best = idx[int(np.argmax(obj.changed(M, A[idx], 1.0)))]
        free[best] = False
        picks.append(best)
        M = M + A[best].T @ A[best]
    np.testing.assert_array_equal(fast.indices, perm[picks])
