"""The paper-reproduction report (``python -m ppps_bench.report --kind paper``).

Built from the FINISHED children of one sweep per cell preset of an MLflow experiment (default
``paper_comparison``; :mod:`.runs` picks the sweep, :mod:`.cli` the options): ``index.md`` with
PNG figures. Table 2, the Eq. 20 workspace check and Figs. 4–5 are computed here from the
nominal mechanism (no run logs them); per preset, Figs. 11–14, the headline table and the
paired tests are statistics of what the runs logged (nothing is refitted or rescored).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ppps_bench import paper
from ppps_bench.axes import DRIVES, POSE_AXES
from ppps_bench.kinematics.mechanism import JOINT_AXES, Mechanism
from ppps_bench.kinematics.sensitivity import sensitivity_poses, sensitivity_study
from ppps_bench.kinematics.structural_errors import BLOCKS
from ppps_bench.kinematics.trajectories import paper_eq20
from ppps_bench.metrics import FIT_BEST_FITNESS, PREDICTION, RANK_METRIC, key
from ppps_bench.report import markdown as md
from ppps_bench.report.figures import (
    EPS_FLOOR_MM,
    ROUND_OFF,
    convergence_figure,
    eps_boxplot_figure,
    error_bars_figure,
    sensitivity_figure,
    term_label,
    trajectory_error_figure,
)
from ppps_bench.report.floor_section import floor_section
from ppps_bench.report.runs import (
    METAHEURISTIC_MODELS,
    REFERENCE_CONFIG,
    Artifacts,
    RunRecord,
    Selection,
    Sweep,
    find_class,
    find_group,
    group_by_model,
)
from ppps_bench.report.statistics import median_iqr, metric_values, smallest_p
from ppps_bench.report.tables import (
    AXIS_SYMBOLS,
    PAPER_METRIC_NOTE,
    TABLE2_STATED_MM,
    TABLE2_TOLERANCE_MM,
    Fig12Ours,
    distinct_values,
    eps_table,
    fig12_claims_table,
    headline_table,
    paper_agreement_statement,
    pose_text,
    ranking_statement,
    table2_entries,
    wilcoxon_table,
)

NO_COMPENSATION = "NoCompensation"


# ---------------------------------------------------------------- paper numbers (to move)
@dataclass(frozen=True)
class Preset:
    """The runs of one cell preset, grouped by model (leaderboard order), and their sweeps."""

    name: str
    groups: dict[str, list[RunRecord]]
    sweeps: tuple[Sweep, ...]

    @property
    def runs(self) -> list[RunRecord]:
        return [run for runs in self.groups.values() for run in runs]

    @property
    def reference(self) -> str | None:
        """Label of the WOA-RBF group, the reference of the paired tests."""
        return find_group(self.groups, REFERENCE_CONFIG)

    def has_none(self) -> bool:
        """Whether a "no compensation" group is present."""
        return find_class(self.groups, NO_COMPENSATION) is not None

    def compensating(self) -> dict[str, list[RunRecord]]:
        """Groups except "no compensation" (whose after equals its before)."""
        return {k: v for k, v in self.groups.items() if v[0].model != NO_COMPENSATION}


def presets(selection: Selection) -> list[Preset]:
    """One :class:`Preset` per cell of the selection."""
    return [
        Preset(cell, group_by_model(selection.of_cell(cell)), tuple(selection.sweeps_of(cell)))
        for cell in selection.cells
    ]


# ---------------------------------------------------------------- Eq. 20
def eq20_limits(mech: Mechanism, n: int | None = None) -> dict[str, Any]:
    """Eq. 20 sampled at ``n`` instants (default: the paper's 600) against Table 1's limits:
    poses outside, and per joint axis the poses whose travel is exceeded, the peak |reading|
    and the limit."""
    n = n or int(paper.PAPER_DATASET["n_trajectory"])
    poses = paper_eq20(n=n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the warning is what is counted here
        inside = mech.check_limits(poses, mode="warn")
    readings = np.abs(mech.joint_readings(poses, limits="off").reshape(n, 4, 3))
    travel = mech.limits.travel
    axes = {
        axis: (
            int((readings[:, :, k] > travel[k]).any(axis=1).sum()),
            float(readings[:, :, k].max()),
            float(travel[k]),
        )
        for k, axis in enumerate(JOINT_AXES)
    }
    tilt = float(mech.tilt_deg(poses).max())
    return {
        "n": n,
        "outside": int((~inside).sum()),
        "axes": axes,
        "tilt": tilt,
        "tilt_limit": float(mech.limits.ball_hinge_deg),
    }


def eq20_section(trajectories: str) -> str:
    """How many Eq. 20 poses leave Table 1's workspace, on which axes, and what the runs used."""
    found = eq20_limits(Mechanism.paper())
    over = [(a, v) for a, v in found["axes"].items() if v[0]]
    within = [a for a, v in found["axes"].items() if not v[0]]
    details = "; ".join(
        f"{a}: {count} poses, peak |reading| {peak:.1f} mm for a travel of ±{limit:g} mm"
        for a, (count, peak, limit) in over
    )
    text = [
        "## Eq. 20: the verification trajectory leaves the workspace",
        f"Sampled at {found['n']} instants as printed, the paper's verification trajectory "
        f"(Eq. 20) has {found['outside']} of {found['n']} poses outside Table 1's limits "
        f"(`Mechanism.check_limits`): the joint travel is exceeded in "
        + (f"{' and '.join(a for a, _ in over)} ({details})" if over else "no axis")
        + (f"; the {', '.join(within)} travel holds" if within else "")
        + f"; the largest ball-hinge tilt is {found['tilt']:.2f}° of ±{found['tilt_limit']:g}°. "
        "The paper does not mention this. The runs below used the trajectory "
        f"{trajectories} (`paper_eq20`: as printed, run with a warning; `paper_eq20_feasible`: its "
        "translation scaled into the travel).",
    ]
    return "\n\n".join(text)


# ---------------------------------------------------------------- kinematics sections
def table2_section() -> str:
    """Table 2: our IK beside the printed drive variations; mismatches bold, with reasons."""
    entries = table2_entries()
    header = ["pose (x, y, z mm; α, β, γ °)", *(f"Δ{d} [mm]" for d in DRIVES)]
    rows, notes = [], []
    for pose, row in zip(paper.TABLE2_POSES, entries, strict=True):
        cells = [pose_text(pose)]
        for e in row:
            if e.mismatch:
                notes.append(e.reason)
                cells.append(f"**{e.ours:.2f}** ≠ {e.theirs:.2f} ({len(notes)})")
            else:
                cells.append(f"{e.ours:.2f}")
        rows.append(cells)
    total = sum(len(row) for row in entries)
    n_bad = len(notes)
    text = [
        "## Table 2: inverse kinematics",
        f"Drive variations Δd = d − d0 from our inverse kinematics (Eq. 6). {total - n_bad} of "
        f"{total} entries agree with the paper to ±{TABLE2_STATED_MM:g} mm (the printed values "
        f"have 2 decimals; the check allows {TABLE2_TOLERANCE_MM:g} mm for their rounding; "
        f"agreeing entries are shown once); the {n_bad} in bold (**ours** ≠ paper) do not. "
        "Reasons (docs/design.md §2):",
        md.table(header, rows),
        "\n".join(f"{i}. {note}" for i, note in enumerate(notes, 1)),
    ]
    return "\n\n".join(text)


def joint_roles(mech: Mechanism) -> dict[str, list[str]]:
    """Driven and passive joints (``Px1`` ...) under the mechanism's actuation, by axis."""
    roles: dict[str, list[str]] = {"driven": [], "passive": []}
    for axis in JOINT_AXES:
        for chain in range(1, 5):
            role = "driven" if f"{axis}{chain}" in mech.actuation.joints else "passive"
            roles[role].append(f"P{axis}{chain}")
    return roles


def passive_effect(mech: Mechanism, poses: np.ndarray, passive: Sequence[str]) -> float:
    """Largest |error-Jacobian entry| of the passive joints' length-error columns (0 = none)."""
    J = mech.error_jacobian(poses)
    columns = [BLOCKS[name[:2]][0].start + int(name[2]) - 1 for name in passive]
    return float(np.abs(J[:, :, columns]).max()) if columns else 0.0


def sensitivity_captions(mech: Mechanism, worst: float) -> dict[str, tuple[str, str, str, str]]:
    """Per case: figure number, chain symbol, title, caption (driven/passive joints computed)."""
    roles = joint_roles(mech)
    passive = roles["passive"]
    zero = (
        f"Under the 3-2-1 actuation the joints {', '.join(passive)} are passive: their length "
        "errors have exactly zero effect (largest |error-Jacobian entry| of their columns over "
        f"the poses: {worst:g})."
    )
    chain1 = [j for j in ("Px1", "Py1", "Pz1") if j in passive]
    single = (
        "All three prismatic joints of chain 1 are driven, so every term acts. "
        if not chain1
        else f"Chain 1's {', '.join(chain1)} are passive, so their δd terms are zero. "
    )
    acting = "; ".join(
        f"δd_{a}: {', '.join(j for j in roles['driven'] if j[1] == a)}" for a in JOINT_AXES
    )
    return {
        "single_chain": ("4", "1", "Fig. 4: 1 mm on one error term of chain 1", single + zero),
        "four_chains": (
            "5",
            "i",
            "Fig. 5: 1 mm on one error term of all four chains",
            zero + f" So each δd curve here is the effect of the driven joints only ({acting}).",
        ),
    }


def peak_table(frame: pd.DataFrame, chain: str) -> str:
    """Peak |pose error| per 1 mm of each term over the poses (round-off shown as 0)."""
    peak = frame.groupby("term", sort=False)[list(POSE_AXES)].agg(lambda s: s.abs().max())
    header = ["term", *(f"max |{AXIS_SYMBOLS[a]}|" for a in POSE_AXES)]
    rows = [
        [term_label(t, chain), *("0" if v < ROUND_OFF else f"{v:.3g}" for v in peak.loc[t])]
        for t in peak.index
    ]
    return md.table(header, rows)


def sensitivity_vs_paper(study: pd.DataFrame) -> str:
    """The one number the paper states for Figs. 4-5, beside ours."""
    rows = study[(study["case"] == "four_chains") & study["term"].str.startswith("lambda")]
    ours = float(rows["x"].abs().max())
    verdict = "agrees with" if abs(ours - paper.FOUR_CHAIN_LAMBDA_X_MM) < 0.01 else "differs from"
    return (
        "The paper states (§4.2) that with errors on all four chains the spherical-joint "
        f"errors affect x most, reaching {paper.FOUR_CHAIN_LAMBDA_X_MM} mm; here the largest x "
        f"effect of a δλ term is {ours:.3g} mm per mm, which {verdict} the paper. (Its "
        "figures are not transcribed numerically, so this is the only value compared.)"
    )


def sensitivity_section(out: Path) -> str:
    """Figs. 4-5 from :func:`ppps_bench.sensitivity.sensitivity_study` and peak tables."""
    mech = Mechanism.paper()
    study = sensitivity_study(mech)
    worst = passive_effect(mech, sensitivity_poses(mech), joint_roles(mech)["passive"])
    n_poses = study["pose_index"].nunique()
    parts = [
        "## Figs. 4–5: sensitivity of the pose error to single error terms",
        f"Linear error model (δP = J δe, Eq. 11) at {n_poses} poses of the Eq. 20 trajectory "
        "scaled into the travel (rotation phase first, then translation). Joint-length terms "
        "δd and spherical-centre terms δλ, 1 mm each; x, y, z in mm, α, β, γ in degrees; "
        f"floating-point round-off below {ROUND_OFF:g} is drawn and listed as 0.",
    ]
    parts.append(sensitivity_vs_paper(study))
    for case, (number, chain, title, caption) in sensitivity_captions(mech, worst).items():
        frame = study[study["case"] == case]
        filename = f"fig0{number}_sensitivity_{case}.png"
        sensitivity_figure(frame, chain, title, out / filename)
        parts += [
            md.figure(filename, title, caption),
            f"Peak |pose error| per 1 mm over the {n_poses} poses (Fig. {number}; mm or deg per "
            "mm):",
            peak_table(frame, chain),
        ]
    return "\n\n".join(parts)


# ---------------------------------------------------------------- per-preset sections
def provenance(preset: Preset) -> str:
    """Preset, sweep, runs, seeds, dataset, trajectory, optimizer settings and git commits."""
    runs = preset.runs
    seeds = {label: [r.seed for r in g] for label, g in preset.groups.items()}
    same = len({tuple(s) for s in seeds.values()}) == 1
    seed_line = (
        md.seed_text(next(iter(seeds.values())))
        if same
        else "; ".join(f"{k}: {md.seed_text(v)}" for k, v in seeds.items())
    )
    n, n_train = distinct_values(runs, "dataset.n"), distinct_values(runs, "dataset.n_train")
    try:
        n_test = str(int(n) - int(n_train))
    except ValueError:
        n_test = "?"
    meta = [r for r in runs if r.model in METAHEURISTIC_MODELS]
    items = {
        "cell preset": f"`{preset.name}`",
        "sweep": md.sweep_text(preset.sweeps),
        "runs": f"{len(runs)} FINISHED children",
        "models": ", ".join(f"{k} (`{v[0].model_config}`)" for k, v in preset.groups.items()),
        "seeds": seed_line,
        "dataset": f"n = {n} poses, split {n_train} train / {n_test} test, input "
        f"{distinct_values(runs, 'dataset.input')}, sampler "
        f"{distinct_values(runs, 'dataset.sampler')} (paper: {paper.PAPER_DATASET['n_poses']}, "
        f"{paper.PAPER_DATASET['n_train']} / {paper.PAPER_DATASET['n_test']})",
        "verification trajectory": f"{distinct_values(runs, 'trajectory.kind')}, "
        f"{distinct_values(runs, 'trajectory.n')} poses",
        "git commit(s)": md.git_text(runs),
    }
    if meta:
        items["PSO/WOA settings"] = (
            f"population {distinct_values(meta, 'model.population_size')}, "
            f"{distinct_values(meta, 'model.max_iter')} iterations, tol "
            f"{distinct_values(meta, 'model.tol')}, {distinct_values(meta, 'model.n_centers')} "
            f"centres, fitness {distinct_values(meta, 'model.fitness')} (paper: population "
            f"{paper.PAPER_OPTIMIZER['population_size']}, {paper.PAPER_OPTIMIZER['max_iter']} "
            f"iterations, tol {paper.PAPER_OPTIMIZER['tol']:g})"
        )
    return md.bullets(items)


def results_section(preset: Preset) -> str:
    """Headline table, the paper-agreement and ranking sentences, the Wilcoxon table."""
    header, rows = headline_table(preset.groups)
    parts = [
        "### Headline numbers",
        "Median [IQR] over seeds of the logged metrics on the verification trajectory; models "
        "in order of their median mean position error after compensation (`"
        f"{RANK_METRIC}`, which ranks them); the paper's values are for WOA-RBF (§6.2, "
        f"abstract). {PAPER_METRIC_NOTE}",
        md.table(header, rows),
    ]
    ref = preset.reference
    if ref is None:
        parts.append("No WOA-RBF runs: the paper comparison and the paired tests are skipped.")
        return "\n\n".join(parts)
    header, rows = wilcoxon_table(preset.groups, ref)
    min_pairs = min((int(row[1]) for row in rows), default=0)
    parts += [
        paper_agreement_statement(preset.groups, ref),
        ranking_statement(preset.groups),
        f"Paired two-sided Wilcoxon signed-rank tests (scipy.stats.wilcoxon, paired by seed) "
        f"of {ref} minus each other model; Δ = median paired difference (negative error Δ and "
        "positive improvement Δ favour WOA-RBF); p ≥ 0.05 means no significant difference, not "
        "equality. With n pairs the smallest possible p is 2/2^n "
        f"({smallest_p(min_pairs):.3g} for the {min_pairs} pairs here).",
        md.table(header, rows),
    ]
    return "\n\n".join(parts)


def padded(curves: Sequence[np.ndarray]) -> np.ndarray:
    """Stack best-so-far curves, extending early-stopped ones with their last value."""
    length = max(len(c) for c in curves)
    return np.vstack([np.pad(c, (0, length - len(c)), mode="edge") for c in curves])


def convergence_section(preset: Preset, artifacts: Artifacts, out: Path) -> str:
    """Fig. 11 from the logged :data:`~ppps_bench.metrics.FIT_BEST_FITNESS` histories of
    PSO-/WOA-RBF."""
    title = "Fig. 11: convergence of PSO and WOA"
    meta = [r for r in preset.runs if r.model in METAHEURISTIC_MODELS]
    curves = {}
    for label, runs in preset.groups.items():
        if runs[0].model in METAHEURISTIC_MODELS:
            logged = [c for c in (artifacts.curve(r, FIT_BEST_FITNESS) for r in runs) if c.size]
            if logged:
                curves[label] = padded(logged)
    if not curves:
        return f"{title}: no PSO-/WOA-RBF run logged `{FIT_BEST_FITNESS}`; figure skipped."
    filename = f"{preset.name}_fig11_convergence.png"
    convergence_figure(curves, "", out / filename, svg=True)
    counts = ", ".join(f"{k}: {v.shape[0]} seeds" for k, v in curves.items())
    caption = (
        "Best fitness (MSE, Eq. 19, of the standardized drive errors; fitness set "
        f"`{distinct_values(meta, 'model.fitness')}`) per iteration, median and IQR band over "
        f"seeds ({counts}), from the logged `{FIT_BEST_FITNESS}` curves. Runs that stopped early "
        "at the tolerance are extended with their final value."
    )
    return md.figure(filename, title, caption)


def prediction_deviations(
    frames: Sequence[pd.DataFrame], reference: str
) -> tuple[np.ndarray, np.ndarray]:
    """From ``test_predictions.csv`` frames: ε = |Δd_hat − Δd| (n, 6) and the relative
    deviation ε / |Δd| (n, 6, NaN where Δd = 0), pooled over the frames, with Δd the columns
    ``<reference>_<drive>`` (``exact``: noise-free drive error; ``true``: measured target)."""
    pred = np.vstack([f[[f"pred_{d}" for d in DRIVES]].to_numpy() for f in frames])
    ref = np.vstack([f[[f"{reference}_{d}" for d in DRIVES]].to_numpy() for f in frames])
    eps = np.abs(pred - ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(ref != 0, eps / np.abs(ref), np.nan)
    return eps, relative


def fig12_claims_section(
    preset: Preset, eps: Mapping[str, np.ndarray], rel: Mapping[str, np.ndarray], reference: str
) -> str:
    """The paper's Fig. 12 claims (quoted) beside our deviations of the same models."""
    rows = []
    for config, claim in paper.PAPER_FIG12_RELATIVE_PCT.items():
        label = find_group(preset.groups, config)
        if label is None:
            continue
        absolute = {d: eps[label][:, k] for k, d in enumerate(DRIVES)}
        rows.append(Fig12Ours(label, claim, rel[label].ravel(), absolute))
    quote = f"The paper (§6.2, on Fig. 12): “{paper.PAPER_FIG12_QUOTE}”"
    if not rows:
        return quote + " None of these models is in these runs, so the claims are not checked."
    header, body = fig12_claims_table(rows, paper.PAPER_FIG12_EPS_MM, paper.PAPER_FIG12_EPS_DRIVES)
    against = "the noise-free drive error" if reference == "exact" else "the measured drive error"
    return "\n\n".join(
        [
            quote,
            "Ours, pooled over the test split, the six drives and the seeds: relative deviation "
            f"= ε / |Δd| per prediction with Δd {against} (the paper does not define its "
            "percentage; predictions with Δd = 0 are left out); the ε bound is the paper's claim "
            "for WOA-RBF, shown for every model:",
            md.table(header, body),
        ]
    )


def prediction_section(preset: Preset, artifacts: Artifacts, out: Path) -> str:
    """Fig. 12 (ε box plots from ``test_predictions.csv``), the paper's claims beside ours, and
    the logged ε table against the same reference."""
    title = "Fig. 12: drive-error prediction deviation ε"
    frames = {
        label: [artifacts.csv(r, "test_predictions.csv") for r in runs]
        for label, runs in preset.groups.items()
    }
    # the noise-free drive error where every run logged it, else the measured target
    exact = all("exact_dx1" in f for group in frames.values() for f in group)
    reference = "exact" if exact else "true"
    eps, rel = {}, {}
    for label, group in frames.items():
        eps[label], rel[label] = prediction_deviations(group, reference)
    filename = f"{preset.name}_fig12_prediction_deviation.png"
    eps_boxplot_figure(eps, out / filename)
    n_samples = ", ".join(f"{k}: {v.shape[0]}" for k, v in eps.items())
    against = (
        "the noise-free drive error at the test inputs (the measured targets also carry tracker "
        "noise, which no model should learn)"
        if reference == "exact"
        else "the measured target (these runs did not log the noise-free drive error)"
    )
    caption = (
        f"ε = |Δd_hat − Δd| per drive on the test split (`test_predictions.csv`), with Δd "
        f"{against}, pooled over seeds (samples: {n_samples}); boxes: quartiles, whiskers: "
        f"1.5 IQR, log scale (values below {EPS_FLOOR_MM:g} mm drawn at {EPS_FLOOR_MM:g})."
    )
    if preset.has_none():
        caption += " For no compensation, ε is the drive error itself: the scale to learn."
    first = key(PREDICTION, f"eps_exact_mean_{DRIVES[0]}")
    exact = exact and all(first in r.metrics for r in preset.runs)
    header, rows = eps_table(preset.groups, exact)
    name = "eps_exact" if exact else "eps"
    logged = f"`{key(PREDICTION, name)}_mean_{{k}}` / `{key(PREDICTION, name)}_max_{{k}}`, " + (
        "ε against the noise-free drive error like the figure"
        if exact
        else "ε against the measured targets (tracker noise included)"
    )
    return "\n\n".join(
        [
            md.figure(filename, title, caption),
            fig12_claims_section(preset, eps, rel, reference),
            f"Median over seeds of the logged {logged} [mm]:",
            md.table(header, rows),
        ]
    )


def representative_seed(preset: Preset, groups: dict[str, list[RunRecord]]) -> int | None:
    """The seed common to ``groups`` whose WOA-RBF (else first model) mean position error after
    is closest to that model's median (lowest such seed on ties)."""
    common = set.intersection(*({r.seed for r in g} for g in groups.values()))
    if not common:
        return None
    ref = groups[preset.reference] if preset.reference in groups else next(iter(groups.values()))
    median = median_iqr(metric_values(ref, RANK_METRIC))[0]
    candidates = [r for r in ref if r.seed in common]
    if not np.isfinite(median):
        return min(common)
    return min(
        candidates, key=lambda r: (abs(r.metrics.get(RANK_METRIC, np.inf) - median), r.seed)
    ).seed


def rises_above(before: np.ndarray, after: np.ndarray) -> dict[str, int]:
    """Per pose axis, the poses where |after| > |before| (the after curve above the before)."""
    counts = (np.abs(np.asarray(after)) > np.abs(np.asarray(before))).sum(axis=0)
    return {a: int(c) for a, c in zip(POSE_AXES, counts, strict=True)}


def harm_sentence(before: np.ndarray, afters: Mapping[str, np.ndarray]) -> str:
    """Names every model whose after curve rises above the before curve, with pose counts."""
    n = len(before)
    named = []
    for label, after in afters.items():
        counts = {a: c for a, c in rises_above(before, after).items() if c}
        if counts:
            where = ", ".join(f"{AXIS_SYMBOLS[a]}: {c}" for a, c in counts.items())
            named.append(f"**{label}** ({where} of {n} poses)")
    if not named:
        return "No model's after curve rises above the before curve on any axis."
    return (
        "After compensation is worse than before (the curve rises above grey) for "
        + "; ".join(named)
        + "."
    )


def trajectory_section(preset: Preset, artifacts: Artifacts, out: Path) -> str:
    """Fig. 13 from ``trajectory_errors.csv`` of one representative seed."""
    title = "Fig. 13: pose error along the verification trajectory"
    groups = preset.compensating() or preset.groups
    seed = representative_seed(preset, groups)
    if seed is None:
        return f"{title}: no seed is shared by all models; figure skipped."
    frames = {
        k: artifacts.csv(next(r for r in g if r.seed == seed), "trajectory_errors.csv")
        for k, g in groups.items()
    }
    before_cols = [f"before_{a}" for a in POSE_AXES]
    first = next(iter(frames.values()))
    before = first[before_cols].to_numpy()
    same = all(np.allclose(f[before_cols].to_numpy(), before) for f in frames.values())
    afters = {k: f[[f"after_{a}" for a in POSE_AXES]].to_numpy() for k, f in frames.items()}
    filename = f"{preset.name}_fig13_trajectory_errors.png"
    trajectory_error_figure(before, afters, "", out / filename, svg=True)
    ref = preset.reference if preset.reference in groups else next(iter(groups))
    caption = (
        f"Reached − target per axis, signed, on a linear scale (x, y, z in mm; α, β, γ in "
        f"degrees) along the "
        f"{len(before)} trajectory poses for seed {seed}, the seed whose {ref} mean position "
        "error after is closest to its median over seeds; grey: before compensation. "
        + (
            "The before curve is the same for every model of this seed. "
            if same
            else "Warning: the before curves of the models differ for this seed. "
        )
        + harm_sentence(before, afters)
        + (
            " No compensation is left out (its after is its before)."
            if preset.has_none() and len(groups) < len(preset.groups)
            else ""
        )
    )
    return md.figure(filename, title, caption)


def error_bars_section(preset: Preset, out: Path) -> str:
    """Fig. 14 from the logged ``before/after {mean,max}_abs_{a}`` metrics."""
    title = "Fig. 14: mean and max pose error before and after compensation"
    groups = preset.compensating() or preset.groups
    by_seed = {r.seed: r for r in preset.runs}  # "before" depends on the seed only

    def stat_arrays(runs: Sequence[RunRecord], phase: str) -> dict[str, np.ndarray]:
        return {
            stat: np.column_stack(
                [metric_values(runs, f"{phase}/{stat}_abs_{a}") for a in POSE_AXES]
            )
            for stat in ("mean", "max")
        }

    stats = {"before compensation": stat_arrays(list(by_seed.values()), "before")}
    stats |= {f"after {k}": stat_arrays(g, "after") for k, g in groups.items()}
    filename = f"{preset.name}_fig14_error_bars.png"
    error_bars_figure(stats, out / filename)
    caption = (
        "Mean and maximum |pose error| per axis on the verification trajectory from the logged "
        "`before/…` and `after/…` metrics: bars are medians over seeds, whiskers the IQR; log "
        "scale. Before compensation depends on the seed only and is shown once."
    )
    return md.figure(filename, title, caption)


def preset_section(preset: Preset, artifacts: Artifacts, out: Path) -> str:
    """Everything for one cell preset."""
    parts = [
        f"## Cell preset `{preset.name}`",
        provenance(preset),
        results_section(preset),
        "### Figures",
        convergence_section(preset, artifacts, out),
        prediction_section(preset, artifacts, out),
        trajectory_section(preset, artifacts, out),
        error_bars_section(preset, out),
        floor_section(preset.name, preset.groups, out),
    ]
    return "\n\n".join(parts)


# ---------------------------------------------------------------- the report
def header_section(selection: Selection, uri: str, command: str) -> str:
    """Title, sources, what is computed here versus read from the runs, how to regenerate."""
    return "\n\n".join(
        [
            "# Reproduction of Shen et al. 2024: WOA-RBF pose-error compensation of a 4-PPPS "
            "parallel mechanism",
            f"Runs: MLflow experiment `{selection.experiment}` in `{uri}`, FINISHED children of "
            f"sweep(s) {', '.join(f'`{s}`' for s in selection.sweep_ids)} only; cell presets "
            + ", ".join(f"`{c}`" for c in selection.cells)
            + ". Table 2, the Eq. 20 workspace check and Figs. 4–5 are computed here from the "
            "nominal mechanism (no run logs them); every other number and figure is a "
            "statistic of what the runs logged.",
            "Regenerate the runs and this report: `experiments/reproduce_paper.sh`; the report "
            f"alone, from these same sweeps: `{command}` (paths relative to the project root).",
        ]
    )


def build_report(client: Any, selection: Selection, out: Path, uri: str, command: str) -> list[str]:
    """The sections of ``index.md``; figures are written into ``out``."""
    found = presets(selection)
    trajectories = distinct_values(list(selection.runs), "trajectory.kind")
    sections = [
        header_section(selection, uri, command),
        table2_section(),
        eq20_section(", ".join(f"`{t}`" for t in trajectories.split(", "))),
        sensitivity_section(out),
    ]
    with Artifacts(client) as artifacts:
        sections += [preset_section(p, artifacts, out) for p in found]
    return sections
