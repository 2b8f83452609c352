"""How the ``paper`` and ``compliant`` preset scales were chosen (run once, printed, not tuned).

1. ``PAPER_SCALE``: the uncompensated mean position error along Eq. 20 is linear in a common
   factor on all tolerances (to first order; the script checks the second-order remainder), so
   the factor is ``0.173 mm / mean_error(scale=1)`` with the mean over seeds 0..19.
2. ``COMPLIANT_MM_PER_KN``: the compliance for which the sink alone (nominal geometry, no
   structural errors) gives the same mean position error along Eq. 20 as the geometric part.

Usage: ``python experiments/calibrate_presets.py``; prints the factors and the check.
"""

from __future__ import annotations

import warnings

import numpy as np

from ppps_bench import paper
from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.kinematics.trajectories import paper_eq20
from ppps_bench.simulation.cell import PAPER_TOLERANCES, Cell, CellSpec, make_cell
from ppps_bench.simulation.compliance import ColumnCompliance
from ppps_bench.simulation.error_distributions import ErrorDistribution
from ppps_bench.simulation.scoring import pose_error

SEEDS = range(20)


def mean_position_error(cell: Cell, trajectory: np.ndarray) -> float:
    return float(np.linalg.norm(pose_error(cell, trajectory, limits="off")[:, :3], axis=1).mean())


def main() -> None:
    warnings.simplefilter("ignore")
    traj = paper_eq20()
    target = paper.PAPER_RESULTS["before/mean_position_error_mm"]
    unit = [
        mean_position_error(CellSpec(ErrorDistribution(PAPER_TOLERANCES)).build(s), traj)
        for s in SEEDS
    ]
    scale = target / float(np.mean(unit))
    print(f"mean position error at scale 1: {np.mean(unit):.4f} mm -> PAPER_SCALE = {scale:.4f}")

    nominal = Mechanism.paper()
    sink = ColumnCompliance(compliance_mm_per_kN=1e-3)
    unit_sink = mean_position_error(Cell(nominal, nominal, compliance=sink), traj)
    compliance = 1e-3 * target / unit_sink
    print(
        f"sink-only mean position error at 1e-3 mm/kN: {unit_sink:.4f} mm -> "
        f"COMPLIANT_MM_PER_KN = {compliance:.3e}"
    )

    for name in ("paper", "tracker", "compliant"):
        errs = [mean_position_error(make_cell(name, s), traj) for s in SEEDS]
        print(
            f"check {name:9s}: mean over seeds 0-19 = {np.mean(errs):.4f} mm "
            f"(std {np.std(errs):.4f}, paper {target})"
        )


if __name__ == "__main__":
    main()
