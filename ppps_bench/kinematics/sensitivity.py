"""Sensitivity of the pose error to single structural-error terms (paper §4.2, Figs. 4-5)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ppps_bench.axes import POSE_AXES
from ppps_bench.checks import as_batch
from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.kinematics.structural_errors import BLOCKS, N_ERRORS
from ppps_bench.kinematics.trajectories import paper_eq20_feasible

#: the paper's six error terms: joint length errors and spherical-centre errors
TERMS = {
    "dx": ("Px", None),
    "dy": ("Py", None),
    "dz": ("Pz", None),
    "lambda_x": ("dS", 0),
    "lambda_y": ("dS", 1),
    "lambda_z": ("dS", 2),
}
CASES = {"single_chain": (0,), "four_chains": (0, 1, 2, 3)}
METHODS = ("linear", "exact")


def term_vector(term: str, chains: tuple[int, ...], magnitude: float = 1.0) -> np.ndarray:
    """The 72-vector with ``magnitude`` on ``term`` of each chain in ``chains`` (0-based)."""
    if term not in TERMS:
        raise ValueError(f"unknown sensitivity term {term!r}; allowed {list(TERMS)}")
    block, axis = TERMS[term]
    e = np.zeros(N_ERRORS)
    start = BLOCKS[block][0].start
    for c in chains:
        e[start + c if axis is None else start + 3 * c + axis] = magnitude
    return e


def sensitivity_poses(mechanism: Mechanism, n: int = 60) -> np.ndarray:
    """Default pose set: ``n`` poses of Eq. 20 scaled into travel (rotation, then translation)."""
    return paper_eq20_feasible(mechanism, n)


def sensitivity_study(
    mechanism: Mechanism | None = None,
    poses: np.ndarray | None = None,
    magnitude: float = 1.0,
    method: str = "linear",
) -> pd.DataFrame:
    """Pose error from ``magnitude`` mm on each term, on chain 1 alone and on all four chains.

    Returns a tidy frame with columns ``case`` (``single_chain``/``four_chains``), ``term``
    (``dx dy dz lambda_x lambda_y lambda_z``), ``pose_index`` and the six pose-error
    components ``x y z`` (mm) and ``alpha beta gamma`` (deg). ``method="linear"`` uses the
    error Jacobian (the paper's error model, Eq. 11); ``"exact"`` runs FK of the erroneous
    mechanism on the nominal drives.
    """
    mech = mechanism if mechanism is not None else Mechanism.paper()
    if method not in METHODS:
        raise ValueError(f"sensitivity method must be one of {METHODS}, got {method!r}")
    if not np.isfinite(magnitude) or magnitude == 0:
        raise ValueError(f"magnitude must be finite and non-zero (mm), got {magnitude}")
    P = sensitivity_poses(mech) if poses is None else as_batch(poses, "poses", "[mm, deg]")[0]
    q = mech.inverse_kinematics(P)
    J = mech.error_jacobian(P) if method == "linear" else None
    frames = []
    for case, chains in CASES.items():
        for term in TERMS:
            e = term_vector(term, chains, magnitude)
            if J is not None:
                dP = J @ e
            else:
                dP = mech.with_errors(mech.errors.to_vector() + e).forward_kinematics(q) - P
            frame = pd.DataFrame(dP, columns=list(POSE_AXES))
            frame.insert(0, "pose_index", np.arange(P.shape[0]))
            frame.insert(0, "term", term)
            frame.insert(0, "case", case)
            frames.append(frame)
    return pd.concat(frames, ignore_index=True)
