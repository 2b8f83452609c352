"""The stress report (``python -m ppps_bench.report --kind stress``): every model's ratio to the
noise floor and its harm over the conditions of ``+experiment=stress``.

A *condition* is one combination of the stresses (:data:`FACTORS`), read from each run's logged
params; a *world* is a condition and a seed. Per model variant and condition the ratio to the
floor is the ratio of means over seeds, ``mean(after) / mean(floor)``
(:func:`~ppps_bench.report.statistics.ratio_of_means`): a single run's error is skewed, so the
median of per-run ratios would be compared with an expectation. Over the conditions the report
gives its median and its range, with the condition at each end, and a run is *harmful* when its
mean position error after compensation exceeds the one before.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ppps_bench.metrics import BEFORE_METRIC, FLOOR_METRIC, RANK_METRIC
from ppps_bench.report import markdown as md
from ppps_bench.report.benchmark import RUNS_CSV, runs_table, write_runs_table
from ppps_bench.report.figures import ratio_grid_figure
from ppps_bench.report.runs import NO_GUARD, RunRecord, Selection
from ppps_bench.report.statistics import metric_values, ratio_of_means
from ppps_bench.report.tables import fmt, worse_than_before


@dataclass(frozen=True)
class Factor:
    """One stress: the logged param that holds it, its name in the report, and the words for
    its values (the value itself where none is given)."""

    param: str
    name: str
    words: Mapping[str, str]

    def level(self, run: RunRecord) -> str:
        value = run.params.get(self.param, "")
        return self.words.get(value, value)


#: the stresses of conf/experiment/stress.yaml, in the order the report lists them
FACTORS = (
    Factor(
        "trajectory.kind",
        "workspace",
        {"paper_eq20_feasible": "reachable", "paper_eq20": "paper box"},
    ),
    Factor("cell.errors.multiplier", "errors ×", {}),
    Factor("cell.tracker.noise_multiplier", "noise ×", {}),
    Factor("dataset.n_train", "n_train", {}),
)
FIGURE = "stress_ratio_to_floor.png"
md_table = tuple[list[str], list[list[str]]]


def condition(run: RunRecord) -> tuple[str, ...]:
    """The run's level of each :data:`FACTORS` stress."""
    return tuple(f.level(run) for f in FACTORS)


def condition_text(levels: Sequence[str]) -> str:
    """``reachable, errors ×1, noise ×2, n_train 125``."""
    return ", ".join(
        level if f.name == "workspace" else f"{f.name}{level}" if f.name.endswith("×") else
        f"{f.name} {level}"
        for f, level in zip(FACTORS, levels, strict=True)
    )  # fmt: skip


def stress_unit(run: RunRecord) -> tuple[str, ...]:
    """What must be unique among stress runs: cell, model config, guard, condition, seed."""
    return (run.cell, *run.variant, *condition(run), str(run.seed))


def _order(value: str) -> tuple[int, float, str]:
    try:
        return (0, float(value), "")
    except ValueError:
        return (1, 0.0, value)


@dataclass
class Variant:
    """One model variant's runs by condition, and its ratio of means per condition."""

    label: str
    model_config: str
    guard: str
    by_condition: dict[tuple[str, ...], list[RunRecord]]

    @property
    def runs(self) -> list[RunRecord]:
        return [r for runs in self.by_condition.values() for r in runs]

    @cached_property
    def ratios(self) -> dict[tuple[str, ...], float]:
        """Per condition, ``mean(after) / mean(floor)`` over its seeds (computed once, after
        :func:`variants` has filled ``by_condition``)."""
        return {
            c: ratio_of_means(
                metric_values(runs, RANK_METRIC), metric_values(runs, FLOOR_METRIC)
            ).ratio
            for c, runs in self.by_condition.items()
        }

    def ratio(self, levels: tuple[str, ...]) -> float:
        return self.ratios.get(levels, np.nan)


def variants(runs: Sequence[RunRecord]) -> list[Variant]:
    """The model variants of ``runs``, unguarded first, each with its runs by condition."""
    out: dict[tuple[str, str], Variant] = {}
    for r in runs:
        v = out.setdefault(r.variant, Variant(r.variant_label, r.model_config, r.guard, {}))
        v.by_condition.setdefault(condition(r), []).append(r)
    return sorted(out.values(), key=lambda v: (v.guard != NO_GUARD, v.model_config, v.guard))


def by_median(variants: Sequence[Variant]) -> list[Variant]:
    """``variants`` by their median ratio to the floor over the conditions, lowest first."""
    return sorted(variants, key=lambda v: _ratio_range(v)[0])


def _ratio_range(v: Variant) -> tuple[float, float, tuple[str, ...], float, tuple[str, ...]]:
    ratios = {c: x for c, x in v.ratios.items() if np.isfinite(x)}
    if not ratios:
        return np.nan, np.nan, (), np.nan, ()
    lo = min(ratios, key=ratios.__getitem__)
    hi = max(ratios, key=ratios.__getitem__)
    return float(np.median(list(ratios.values()))), ratios[lo], lo, ratios[hi], hi


def summary_table(unguarded: Sequence[Variant], guarded: Mapping[str, Variant]) -> md_table:
    """Per model, in the order given: the ratio to the floor over the conditions (median,
    range and where each end lies) and its runs worse than uncompensated, unguarded and
    guarded."""
    header = [
        "model",
        "conditions × seeds",
        "after / floor: median over conditions",
        "lowest (condition)",
        "highest (condition)",
        "runs worse than uncompensated, unguarded",
        "runs worse than uncompensated, "
        + " / ".join(sorted({f"guard={v.guard}" for v in guarded.values()}) or ["guarded"]),
    ]
    rows = []
    for v in unguarded:
        med, lo, lo_c, hi, hi_c = _ratio_range(v)
        g = guarded.get(v.model_config)
        rows.append(
            [
                v.label,
                f"{len(v.by_condition)} × {len(v.runs) // max(len(v.by_condition), 1)}",
                fmt(med, ".3g"),
                f"{fmt(lo, '.3g')} ({condition_text(lo_c)})" if lo_c else "—",
                f"{fmt(hi, '.3g')} ({condition_text(hi_c)})" if hi_c else "—",
                harm_text(v.runs),
                harm_text(g.runs) if g is not None else "not run",
            ]
        )
    return header, rows


def harm_text(runs: Sequence[RunRecord]) -> str:
    """``k of n`` runs worse than uncompensated, and the worst after/before ratio among them."""
    worse = worse_than_before(runs)
    if not worse:
        return f"0 of {len(runs)}"
    worst = max(
        r.metrics[RANK_METRIC] / r.metrics[BEFORE_METRIC]
        if r.metrics[BEFORE_METRIC] > 0
        else np.inf
        for r in worse
    )
    return f"{len(worse)} of {len(runs)} (worst {worst:.3g} × before)"


def factor_table(unguarded: Sequence[Variant]) -> md_table:
    """Per model and stress level: the median over the other stresses of the ratio of means."""
    levels = [
        (i, f, level)
        for i, f in enumerate(FACTORS)
        for level in sorted({c[i] for v in unguarded for c in v.by_condition}, key=_order)
    ]
    header = ["model", *(f"{f.name} {level}".replace("× ", "×") for _, f, level in levels)]
    rows = []
    for v in unguarded:
        ratios = v.ratios
        row = [v.label]
        for i, _, level in levels:
            values = [x for c, x in ratios.items() if c[i] == level and np.isfinite(x)]
            row.append(fmt(float(np.median(values)), ".3g") if values else "—")
        rows.append(row)
    return header, rows


def condition_table(
    unguarded: Sequence[Variant], conditions: Sequence[tuple[str, ...]]
) -> md_table:
    """Every condition (rows) × model (columns): the ratio of means over seeds, with the seeds
    worse than uncompensated in brackets where there are any."""
    header = [f.name for f in FACTORS] + [v.label for v in unguarded]
    rows = []
    for c in conditions:
        row = list(c)
        for v in unguarded:
            runs = v.by_condition.get(c, [])
            worse = len(worse_than_before(runs))
            row.append(fmt(v.ratio(c), ".3g") + (f" ({worse} worse)" if worse else ""))
        rows.append(row)
    return header, rows


def build_report(
    client: object, selection: Selection, out: Path, uri: str, command: str
) -> list[str]:
    """The sections of the stress report's ``index.md``; the figure and :data:`RUNS_CSV` go to
    ``out``."""
    write_runs_table(runs_table({selection.experiment: selection.runs}), out / RUNS_CSV)
    runs = list(selection.runs)
    all_variants = variants(runs)
    unguarded = by_median([v for v in all_variants if v.guard == NO_GUARD])
    guarded = {v.model_config: v for v in all_variants if v.guard != NO_GUARD}
    conditions = sorted(
        {c for v in all_variants for c in v.by_condition},
        key=lambda c: tuple(_order(x) for x in c),
    )
    seeds = sorted({r.seed for r in runs})
    ratio_grid_figure(
        np.array([[v.ratio(c) for v in unguarded] for c in conditions], dtype=float),
        [condition_text(c) for c in conditions],
        [v.label for v in unguarded],
        "Mean position error after / noise floor (ratio of means over seeds)",
        out / FIGURE,
        "after / noise floor",
    )
    stresses = "; ".join(
        f"{f.name.rstrip(' ×')} ({f.param}): "
        + ", ".join(sorted({condition(r)[i] for r in runs}, key=_order))
        for i, f in enumerate(FACTORS)
    )
    below = {v.label: sum(x < 1 for x in v.ratios.values() if np.isfinite(x)) for v in unguarded}
    below_text = (
        "Below 1 means better than the floor, which is possible: the floor is what the noise "
        "leaves to an unbiased identification of the cell's drawn parameters (the Cramér–Rao "
        "bound of docs/design.md §6), and an estimator that shrinks its prediction toward "
        "zero can beat that where the errors are small beside the noise. Conditions below 1: "
        + ", ".join(f"{label} {k} of {len(conditions)}" for label, k in below.items() if k)
        + "."
        if any(below.values())
        else ""
    )
    return [
        "# Stress: each method's ratio to the noise floor, and its harm, over the conditions",
        f"Runs: MLflow experiment `{selection.experiment}` in `{uri}`, FINISHED children of "
        f"sweep(s) {', '.join(f'`{s}`' for s in selection.sweep_ids)}, cell preset(s) "
        + ", ".join(f"`{c}`" for c in selection.cells)
        + f"; {len(conditions)} conditions × seeds {md.seed_text(seeds)}. Code: the runs' git "
        f"commit(s) {md.git_text(runs)}. Every run: [`{RUNS_CSV}`]({RUNS_CSV}). Regenerate: "
        f"`{command}`.",
        f"The stresses: {stresses}. Per condition, a model's ratio to the floor is "
        f"`mean({RANK_METRIC}) / mean({FLOOR_METRIC})` over the seeds (the ratio of means: a "
        "single run's error is skewed); a run is worse than uncompensated when its mean "
        "position error after exceeds the one before.",
        "## Over every condition",
        md.table(*summary_table(unguarded, guarded)),
        below_text,
        "## By stress",
        "Median over the other stresses of the per-condition ratio to the floor (unguarded):",
        md.table(*factor_table(unguarded)),
        md.figure(
            FIGURE,
            "Ratio to the noise floor, per condition and model (unguarded)",
            "Each cell: the ratio of means over the seeds; 1 is what the measurements allow.",
        ),
        "## Every condition",
        md.table(*condition_table(unguarded, conditions)),
    ]
