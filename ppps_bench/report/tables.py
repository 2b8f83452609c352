"""Summaries of logged metrics: median [IQR] over seeds, paired Wilcoxon tests, Table 2.

Every number here is a statistic of values the runs logged (DESIGN.md §6 names), except
Table 2, which no run logs and which is recomputed from the nominal mechanism.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from ppps_bench import paper
from ppps_bench.axes import DRIVES, POSE_AXES, POSE_UNITS
from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.report.runs import MODEL_LABELS, PAPER_RANKING, RunRecord, find_group

AXIS_SYMBOLS = dict(zip(POSE_AXES, ["x", "y", "z", "α", "β", "γ"], strict=True))
AXIS_UNITS = dict(zip(POSE_AXES, POSE_UNITS, strict=True))
#: printed Table 2 has 2 decimals: a difference above this (mm) is a real mismatch
TABLE2_TOLERANCE_MM = 0.015
#: significance level used in the generated sentences
ALPHA = 0.05

Groups = Mapping[str, Sequence[RunRecord]]


def metric_values(runs: Sequence[RunRecord], key: str) -> np.ndarray:
    """The logged value of ``key`` for each run (NaN where a run did not log it)."""
    return np.array([run.metrics.get(key, np.nan) for run in runs], dtype=float)


def median_iqr(values: np.ndarray) -> tuple[float, float, float]:
    """``(median, q1, q3)`` ignoring NaNs; all NaN when nothing is finite."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return (np.nan, np.nan, np.nan)
    q1, med, q3 = np.percentile(finite, [25, 50, 75])
    return float(med), float(q1), float(q3)


def fmt(value: float, spec: str) -> str:
    """``value`` formatted with ``spec``; ``n/a`` for NaN."""
    return "n/a" if not np.isfinite(value) else format(value, spec)


def fmt_median_iqr(values: np.ndarray, spec: str) -> str:
    """``median [q1, q3]``."""
    med, q1, q3 = median_iqr(values)
    if not np.isfinite(med):
        return "n/a"
    return f"{fmt(med, spec)} [{fmt(q1, spec)}, {fmt(q3, spec)}]"


@dataclass(frozen=True)
class HeadlineRow:
    """One row of the headline table: a logged metric, how to print it, the paper's value."""

    key: str
    label: str
    spec: str

    @property
    def paper_value(self) -> float | None:
        return paper.PAPER_RESULTS.get(self.key)


def headline_rows() -> list[HeadlineRow]:
    """The headline metrics in table order: per-axis mean/max improvement, pose, position, time."""
    rows = [
        HeadlineRow(
            f"improvement/{stat}_{a}_pct", f"{stat} {AXIS_SYMBOLS[a]} improvement [%]", ".1f"
        )
        for stat in ("mean", "max")
        for a in POSE_AXES
    ]
    rows += [
        HeadlineRow("improvement/mean_pose_pct", "**mean pose accuracy improvement [%]**", ".2f"),
        HeadlineRow("before/mean_position_error_mm", "mean position error before [mm]", ".3g"),
        HeadlineRow("after/mean_position_error_mm", "mean position error after [mm]", ".3g"),
        HeadlineRow("fit_seconds", "fit time [s]", ".3g"),
    ]
    return rows


def headline_table(groups: Groups) -> tuple[list[str], list[list[str]]]:
    """Header and rows: metric, the paper's WOA-RBF value, then median [IQR] per model."""
    header = ["metric", "paper (WOA-RBF)", *groups]
    body = []
    for row in headline_rows():
        theirs = row.paper_value
        cells = [row.label, "—" if theirs is None else format(theirs, "g")]
        cells += [
            fmt_median_iqr(metric_values(runs, row.key), row.spec) for runs in groups.values()
        ]
        body.append(cells)
    return header, body


def eps_table(groups: Groups) -> tuple[list[str], list[list[str]]]:
    """Median over seeds of the logged mean / max prediction deviation ε per drive [mm]."""
    header = ["model", *(f"Δ{d} mean / max" for d in DRIVES)]
    body = []
    for label, runs in groups.items():
        cells = [label]
        for d in DRIVES:
            mean = median_iqr(metric_values(runs, f"prediction/eps_mean_{d}"))[0]
            top = median_iqr(metric_values(runs, f"prediction/eps_max_{d}"))[0]
            cells.append(f"{fmt(mean, '.2g')} / {fmt(top, '.2g')}")
        body.append(cells)
    return header, body


@dataclass(frozen=True)
class PairedTest:
    """Wilcoxon signed-rank test of reference minus other, paired by seed."""

    n: int
    median_difference: float
    p_value: float


def paired_wilcoxon(
    reference: Sequence[RunRecord], other: Sequence[RunRecord], key: str
) -> PairedTest:
    """Two-sided Wilcoxon signed-rank test on ``key`` over the seeds both groups have."""
    ref = {r.seed: r.metrics.get(key, np.nan) for r in reference}
    oth = {r.seed: r.metrics.get(key, np.nan) for r in other}
    seeds = sorted(
        s for s in ref.keys() & oth.keys() if np.isfinite(ref[s]) and np.isfinite(oth[s])
    )
    diff = np.array([ref[s] - oth[s] for s in seeds], dtype=float)
    if diff.size == 0:
        return PairedTest(0, np.nan, np.nan)
    if not np.any(diff):
        return PairedTest(diff.size, 0.0, 1.0)
    from scipy.stats import wilcoxon

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small-sample notes; the table states n
        p = float(wilcoxon(diff).pvalue)
    return PairedTest(diff.size, float(np.median(diff)), p)


#: metrics compared between WOA-RBF and each other model: (key, label, unit)
TESTED_METRICS = (
    ("improvement/mean_pose_pct", "mean pose improvement", "%"),
    ("after/mean_position_error_mm", "mean position error after", "mm"),
)


def wilcoxon_table(groups: Groups, reference: str) -> tuple[list[str], list[list[str]]]:
    """``reference`` against each other model on :data:`TESTED_METRICS` (p and median diff)."""
    header = ["other model", "pairs"]
    for _, label, unit in TESTED_METRICS:
        header += [f"Δ {label} [{unit}] (median)", "p"]
    body = []
    for label, runs in groups.items():
        if label == reference:
            continue
        tests = [paired_wilcoxon(groups[reference], runs, key) for key, _, _ in TESTED_METRICS]
        cells = [label, str(tests[0].n)]
        for test in tests:
            cells += [fmt(test.median_difference, ".3g"), fmt(test.p_value, ".3g")]
        body.append(cells)
    return header, body


def _median(groups: Groups, label: str, key: str) -> float:
    return median_iqr(metric_values(groups[label], key))[0]


def ranking_statement(groups: Groups) -> str:
    """Whether the paper's WOA-RBF > PSO-RBF > RBF holds, on both tested metrics (medians)."""
    labels = [find_group(groups, m) for m in PAPER_RANKING]
    missing = [
        MODEL_LABELS[m] for m, label in zip(PAPER_RANKING, labels, strict=True) if label is None
    ]
    if missing:
        return (
            "The paper's ranking WOA-RBF > PSO-RBF > RBF **cannot be checked**: these runs "
            f"contain no {', '.join(missing)} model."
        )
    present = [label for label in labels if label is not None]
    sentences = []
    for key, name, unit in TESTED_METRICS:
        higher_better = key.startswith("improvement/")
        meds = [_median(groups, label, key) for label in present]
        ordered = all((a > b) if higher_better else (a < b) for a, b in pairwise(meds))
        spec = ".2f" if unit == "%" else ".3g"
        values = ", ".join(
            f"{label} {fmt(m, spec)} {unit}" for label, m in zip(present, meds, strict=True)
        )
        ranked = sorted(zip(meds, present, strict=True), reverse=higher_better)
        observed = " > ".join(label for _, label in ranked)
        verdict = "holds" if ordered else "does **not** hold"
        sentences.append(
            f"by the median {name} ({values}; best first: {observed}) the paper's ranking {verdict}"
        )
    test = paired_wilcoxon(groups[present[0]], groups[present[1]], TESTED_METRICS[0][0])
    significance = "significant" if test.p_value < ALPHA else "not significant"
    return (
        "**Ranking WOA-RBF > PSO-RBF > RBF:** "
        + "; ".join(sentences)
        + f". The WOA-RBF vs PSO-RBF difference in mean pose improvement is {significance} "
        f"at {ALPHA} (Wilcoxon p = {fmt(test.p_value, '.3g')}, {test.n} paired seeds)."
    )


def smallest_p(n: int) -> float:
    """The smallest two-sided p-value an exact Wilcoxon test can give with ``n`` pairs."""
    return 2.0 / 2.0**n if n > 0 else float("nan")


def paper_agreement_statement(groups: Groups, reference: str) -> str:
    """Which of the paper's headline numbers fall outside the reference model's IQR."""
    outside, inside = [], []
    for row in headline_rows():
        theirs = row.paper_value
        if theirs is None:
            continue
        values = metric_values(groups[reference], row.key)
        med, q1, q3 = median_iqr(values)
        text = f"{row.label.strip('*')}: paper {theirs:g}, ours {fmt_median_iqr(values, row.spec)}"
        (inside if np.isfinite(med) and q1 <= theirs <= q3 else outside).append(text)
    if not outside:
        return f"All {len(inside)} paper values lie within our {reference} interquartile range."
    return (
        f"**Our {reference} results differ from the paper's:** {len(outside)} of "
        f"{len(outside) + len(inside)} paper values lie outside our interquartile range over "
        "seeds (" + "; ".join(outside) + ")."
    )


@dataclass(frozen=True)
class Table2Entry:
    """One drive variation of Table 2: ours (Eq. 6), the paper's, and why they differ."""

    ours: float
    theirs: float
    mismatch: bool
    reason: str | None


def table2_entries(mechanism: Mechanism | None = None) -> list[list[Table2Entry]]:
    """Our inverse kinematics of the six Table 2 poses beside the printed drive variations.

    Mismatch: more than :data:`TABLE2_TOLERANCE_MM` apart. The reason comes from
    :data:`ppps_bench.paper.TABLE2_CONTRADICTION_REASONS` (DESIGN.md §2); a mismatch not
    explained there, or a listed entry that matches, is said so.
    """
    mech = mechanism if mechanism is not None else Mechanism.paper()
    ours = mech.inverse_kinematics(paper.TABLE2_POSES, limits="off")
    table = []
    for i, pose_row in enumerate(ours):
        row = []
        for j, value in enumerate(pose_row):
            theirs = float(paper.TABLE2_DRIVES[i, j])
            mismatch = abs(value - theirs) > TABLE2_TOLERANCE_MM
            listed = paper.TABLE2_CONTRADICTION_REASONS.get((i, j))
            if mismatch and listed is None:
                listed = "not explained in DESIGN.md §2"
            elif not mismatch and listed is not None:
                listed = f"listed in DESIGN.md §2 ({listed}) but matches here"
            row.append(Table2Entry(float(value), theirs, mismatch, listed))
        table.append(row)
    return table


def pose_text(pose: np.ndarray) -> str:
    """``(x, y, z mm; α, β, γ °)`` of one Table 2 pose."""
    return "({:g}, {:g}, {:g}; {:g}, {:g}, {:g})".format(*pose)
