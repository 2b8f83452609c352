"""Synthetic test data: structural errors, poses and drive errors (no simulation cell needed).

``Y = IK_true(X) - IK_nom(X)`` (docs/design.md §5, noise-free) for a random structural error
vector: N(0, 0.1 mm) on the length/position blocks (0:24, 60:72), N(0, 1e-4) on the
direction blocks (24:60); poses uniform in x, y +-100 mm, z 1055-1115 mm, angles +-1.5 deg.
"""

from __future__ import annotations

import numpy as np

from ppps_bench.kinematics.mechanism import Mechanism


def random_errors(
    rng: np.random.Generator, length_mm: float = 0.1, direction: float = 1e-4
) -> np.ndarray:
    """A 72-vector of structural errors (see module doc)."""
    e = rng.normal(0.0, length_mm, 72)
    e[24:60] = rng.normal(0.0, direction, 36)
    return e


def random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` poses (n, 6) [mm, deg] uniform in the box of the module doc."""
    lo = np.array([-100.0, -100.0, 1055.0, -1.5, -1.5, -1.5])
    hi = np.array([100.0, 100.0, 1115.0, 1.5, 1.5, 1.5])
    return lo + rng.random((n, 6)) * (hi - lo)


def drive_errors(true: Mechanism, nominal: Mechanism, X: np.ndarray) -> np.ndarray:
    """``IK_true(X) - IK_nom(X)`` (N, 6) mm, workspace checks off."""
    return true.inverse_kinematics(X, limits="off") - nominal.inverse_kinematics(X, limits="off")


def synthetic_dataset(
    n_train: int = 300, n_test: int = 200, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Mechanism]:
    """``(X_train, Y_train, X_test, Y_test, true_mechanism)`` for the paper geometry."""
    rng = np.random.default_rng(seed)
    nominal = Mechanism.paper()
    true = nominal.with_errors(random_errors(rng))
    X = random_poses(rng, n_train + n_test)
    Y = drive_errors(true, nominal, X)
    return X[:n_train], Y[:n_train], X[n_train:], Y[n_train:], true


def reachable_candidates(seed: int, n: int, m: int) -> tuple[Mechanism, np.ndarray, np.ndarray]:
    """The paper mechanism, ``n`` reachable candidate poses and ``m`` region poses of the box
    around Eq. 20 scaled into the travel (+10 %), from one generator of ``seed`` (design tests)."""
    from ppps_bench.kinematics.trajectories import paper_eq20_feasible
    from ppps_bench.kinematics.workspace import PoseBox, reachable_poses

    mech = Mechanism.paper()
    box = PoseBox.around(paper_eq20_feasible(mech), 0.1)
    rng = np.random.default_rng(seed)
    candidates = reachable_poses(mech, box, n, rng, "uniform")
    return mech, candidates, reachable_poses(mech, box, m, rng, "uniform")
