"""The benchmark report's "How many measurements" section, from ``+experiment=design_curve``.

Per cell and design (``dataset.design``), the mean over seeds of the error after compensation
and of the noise floor at each budget (``dataset.n_train`` shots), the shots each design needs
for :data:`TARGETS_MM`, the issue's goals on the tracker cell, and a figure of the poses a
D-optimal design chooses beside a uniform draw.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ppps_bench.design.names import DESIGNS
from ppps_bench.metrics import FLOOR_METRIC, RANK_METRIC
from ppps_bench.report import markdown as md
from ppps_bench.report.runs import RunRecord, Selection
from ppps_bench.report.statistics import metric_values
from ppps_bench.report.tables import length_text, worse_text

#: the accuracy targets of the design study, mm (issue 23: 0.01, 0.005 and the paper's 0.002)
TARGETS_MM = (0.01, 0.005, 0.002)
#: the design study's goals: (cell, target mm, largest budget in shots)
GOALS = (("tracker", 0.005, 125), ("tracker", 0.002, 500))
CURVES_FIGURE = "design_curves.png"
POSES_FIGURE = "design_poses.png"
#: the budget and design of the chosen-poses figure
FIGURE_BUDGET, FIGURE_DESIGN = 125, "d_optimal"


def design_of(run: RunRecord) -> str:
    return run.params.get("dataset.design", "uniform")


def design_unit(run: RunRecord) -> tuple[str, ...]:
    """What must be unique among design-curve runs: cell, model, guard, design, shots, seed."""
    return (run.cell, *run.variant, design_of(run), str(run.n_train), str(run.seed))


@dataclass
class DesignCurves:
    """``frames[cell][design]``: index the budget in shots; columns ``after`` and ``floor``
    (means over seeds, mm), ``after_se`` (standard error of the mean), ``seeds``."""

    frames: dict[str, dict[str, pd.DataFrame]]

    def needed(self, cell: str, design: str, target: float, column: str = "after") -> int | None:
        """The smallest budget whose mean is at or below ``target`` (a grid point)."""
        frame = self.frames[cell][design]
        below = frame.index[frame[column].to_numpy() <= target]
        return int(below.min()) if len(below) else None

    @property
    def budgets(self) -> list[int]:
        return sorted({int(n) for d in self.frames.values() for f in d.values() for n in f.index})


def design_curves(selection: Selection) -> DesignCurves:
    """Means over seeds per cell, design and budget."""
    frames: dict[str, dict[str, pd.DataFrame]] = {}
    for cell in selection.cells:
        runs = selection.of_cell(cell)
        frames[cell] = {}
        for design in [d for d in DESIGNS if any(design_of(r) == d for r in runs)]:
            rows = {}
            for n in sorted({r.n_train for r in runs if design_of(r) == design}):
                mine = [r for r in runs if design_of(r) == design and r.n_train == n]
                after = metric_values(mine, RANK_METRIC)
                floor = metric_values(mine, FLOOR_METRIC)
                after = after[np.isfinite(after)]
                rows[n] = {
                    "after": float(after.mean()) if after.size else np.nan,
                    "after_se": float(after.std(ddof=1) / np.sqrt(after.size))
                    if after.size > 1
                    else np.nan,
                    "floor": float(np.nanmean(floor)) if np.isfinite(floor).any() else np.nan,
                    "seeds": int(after.size),
                }
            frames[cell][design] = pd.DataFrame.from_dict(rows, orient="index")
    return DesignCurves(frames)


def _needed_text(n: int | None, largest: int) -> str:
    return f"> {largest}" if n is None else str(n)


def _largest(curves: DesignCurves, cell: str, design: str) -> int:
    return int(curves.frames[cell][design].index.max())


def needed_table(curves: DesignCurves) -> tuple[list[str], list[list[str]]]:
    """Per cell and design, the shots needed for each target: by the error after (mean over
    seeds) and by the design's floor."""
    header = [
        "cell",
        "design",
        *(f"shots for {t:g} mm (after)" for t in TARGETS_MM),
        *(f"shots for {t:g} mm (floor)" for t in TARGETS_MM),
    ]
    rows = []
    for cell, per in curves.frames.items():
        for design in per:
            rows.append(
                [
                    f"`{cell}`",
                    design,
                    *(
                        _needed_text(curves.needed(cell, design, t), _largest(curves, cell, design))
                        for t in TARGETS_MM
                    ),
                    *(
                        _needed_text(
                            curves.needed(cell, design, t, "floor"), _largest(curves, cell, design)
                        )
                        for t in TARGETS_MM
                    ),
                ]
            )
    return header, rows


def means_table(curves: DesignCurves, cell: str) -> tuple[list[str], list[list[str]]]:
    """Per design (rows) and budget (columns): mean after ± SE, and the mean floor."""
    budgets = curves.budgets
    header = ["design", *(f"{n} shots" for n in budgets)]
    rows = []
    for design, frame in curves.frames[cell].items():
        row = [design]
        for n in budgets:
            if n not in frame.index:
                row.append("—")
                continue
            f = frame.loc[n]
            se = f"± {length_text(f['after_se'], '.2g')}" if np.isfinite(f["after_se"]) else ""
            row.append(f"{length_text(f['after'])} {se} (floor {length_text(f['floor'])})")
        rows.append(row)
    return header, rows


def goal_rows(curves: DesignCurves) -> tuple[list[str], list[list[str]]]:
    """Each goal: met or not, by which design, and where not, the best design's mean error
    and floor at the budget and the factor it is off by."""
    header = [
        "goal",
        "met",
        "best design at the budget",
        "its mean error after",
        "its floor",
        "uniform at the budget",
        "uniform needs",
    ]
    rows = []
    for cell, target, budget in GOALS:
        goal = f"`{cell}`: {target:g} mm from ≤ {budget} shots"
        per = curves.frames.get(cell)
        at = {d: f.loc[budget] for d, f in (per or {}).items() if budget in f.index}
        if not at:
            rows.append([goal, f"not run: no {budget}-shot runs on `{cell}`", *["—"] * 5])
            continue
        best = min(at, key=lambda d: at[d]["after"])
        after, floor = at[best]["after"], at[best]["floor"]
        reached = [
            d for d in per if (k := curves.needed(cell, d, target)) is not None and k <= budget
        ]
        uniform = at.get("uniform")
        rows.append(
            [
                goal,
                f"yes ({', '.join(reached)})"
                if reached
                else f"no: {after / target:.2f} × the target",
                best,
                length_text(after),
                length_text(floor),
                length_text(uniform["after"]) if uniform is not None else "—",
                _needed_text(
                    curves.needed(cell, "uniform", target), _largest(curves, cell, "uniform")
                )
                if "uniform" in per
                else "—",
            ]
        )
    return header, rows


def poses_figure(out: Path) -> str:
    """The chosen-poses figure: a D-optimal design beside a uniform draw on the tracker cell."""
    from ppps_bench.design.plan import plan
    from ppps_bench.report.figures import design_poses_figure

    p = plan("tracker", FIGURE_BUDGET, FIGURE_DESIGN, seed=0)
    uniform = p.candidates[p.uniform.indices]
    design_poses_figure(p.candidates, p.poses, uniform, FIGURE_DESIGN, out / POSES_FIGURE)
    return md.figure(
        POSES_FIGURE,
        f"The {FIGURE_BUDGET} poses a {FIGURE_DESIGN.replace('_', '-')} design chooses",
        f"Grey: the {len(p.candidates)} reachable candidates of the tracker cell; red: the "
        f"design's {FIGURE_BUDGET} poses (design seed 0, as in the runs); blue: a uniform draw "
        "of as many. Left: position x–y, middle: z against the tilt √(α² + β²), right: the "
        "attitude angles α and β.",
    )


def design_section(
    selection: Selection | None, missing: str | None, out: Path, figure: bool = True
) -> str:
    """The "How many measurements" section of the benchmark report."""
    title = "## How many measurements"
    if selection is None:
        return f"{title}\n\nNo design-curve runs: {missing}"
    from ppps_bench.report.figures import design_curve_figure

    curves = design_curves(selection)
    runs = list(selection.runs)
    design_curve_figure(
        curves.frames,
        TARGETS_MM,
        out / CURVES_FIGURE,
    )
    models = sorted({f"`{r.cell}`: {r.label} (`model={r.model_config}`)" for r in runs})
    parts = [
        title,
        md.bullets(
            {
                "sweep": md.sweep_text(selection.sweeps),
                "runs": f"{len(runs)} FINISHED children of MLflow experiment "
                f"`{selection.experiment}`",
                "models": ", ".join(models),
                "budgets (dataset.n_train shots, one shot per pose)": ", ".join(
                    map(str, curves.budgets)
                ),
                "seeds": md.seed_text(sorted({r.seed for r in runs})),
                "git commit(s)": md.git_text(runs),
                "runs worse than uncompensated": worse_text(runs),
            }
        ),
        "A design chooses the training poses among reachable candidates from the nominal model "
        "and the tracker's noise model only; it is one plan for every seed (dataset.design_seed)"
        ", while the seeds vary the cell and the noise. Means over seeds (the goals are stated "
        "as means):",
        md.figure(
            CURVES_FIGURE,
            "Design learning curves",
            f"Mean over seeds of `{RANK_METRIC}` (solid) and of the design's noise floor "
            "(dashed, same colour) against the budget in shots, log–log; dotted: the "
            + ", ".join(f"{t:g} mm" for t in TARGETS_MM)
            + " targets.",
        ),
        "Shots each design needs to reach a target, the smallest budget of the grid whose mean "
        "is at or below it (a grid point), by the error after compensation and by the floor:",
        md.table(*needed_table(curves)),
        "The goals (issue 23), on the tracker cell:",
        md.table(*goal_rows(curves)),
    ]
    for cell in curves.frames:
        parts += [
            f"Mean error after ± SE (floor) on `{cell}`:",
            md.table(*means_table(curves, cell)),
        ]
    if figure:
        parts.append(poses_figure(out))
    return "\n\n".join(parts)
