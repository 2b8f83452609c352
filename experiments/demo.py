"""Mechanism demo: Table 2 beside the paper, and an error-Jacobian summary.

Run ``python -m ppps_bench.demo``.
"""

from __future__ import annotations

import numpy as np
from rich.console import Console
from rich.table import Table

from ppps_bench import paper
from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.kinematics.sensitivity import sensitivity_poses
from ppps_bench.kinematics.structural_errors import BLOCKS, error_names


def table2(console: Console, mech: Mechanism) -> None:
    ours = mech.inverse_kinematics(paper.TABLE2_POSES)
    table = Table(title="Table 2: drive variations, mm: ours (Eq. 6) / paper (* contradicts Eq. 6)")
    table.add_column("x y z [mm] α β γ [°]", no_wrap=True)
    for name in mech.drive_names:
        table.add_column(name, justify="right")
    for r, pose in enumerate(paper.TABLE2_POSES):
        cells = []
        for c in range(6):
            mark = "*" if (r, c) in paper.TABLE2_CONTRADICTIONS else ""
            cells.append(f"{ours[r, c]:.2f} / {paper.TABLE2_DRIVES[r, c]:.2f}{mark}")
        table.add_row(" ".join(f"{v:g}" for v in pose), *cells)
    console.print(table)
    for (r, c), why in paper.TABLE2_CONTRADICTION_REASONS.items():
        console.print(f"  * row {r + 1}, {mech.drive_names[c]}: {why}")


def jacobian_summary(console: Console, mech: Mechanism) -> None:
    poses = sensitivity_poses(mech)
    J = mech.error_jacobian(poses)
    table = Table(title=f"Error Jacobian (Eq. 11), {len(poses)} poses: max |dP/de| per block")
    table.add_column("block")
    units = ["mm", "mm", "mm", "°", "°", "°"]
    for axis, unit in zip(["x", "y", "z", "α", "β", "γ"], units, strict=True):
        table.add_column(f"{axis} [{unit}/unit]", justify="right")
    for name, (sl, _) in BLOCKS.items():
        peak = np.abs(J[:, :, sl]).max(axis=(0, 2))
        table.add_row(name, *[f"{v:.3g}" for v in peak])
    console.print(table)
    zero = [n for n, col in zip(error_names(), np.abs(J).max(axis=(0, 1)), strict=True) if col == 0]
    console.print(
        f"  {len(zero)} of 72 columns are exactly zero under the 3-2-1 actuation (they move only"
        f" passive joints): {', '.join(zero)}"
    )


def main() -> None:
    console = Console()
    mech = Mechanism.paper()
    table2(console, mech)
    jacobian_summary(console, mech)


if __name__ == "__main__":
    main()
