"""``python -m ppps_bench.report``: the paper-reproduction report, built from tracked runs.

Reads the FINISHED multirun children of one experiment (tag ``experiment``, default
``paper_comparison``) for each error preset from an MLflow store and writes
``<out>/<name>/index.md`` with PNG figures: Table 2, Figs. 4-5 (computed here, since no run
logs them), then per preset Figs. 11-14 and the headline table (statistics of what the runs
logged; nothing is refitted or rescored). A missing store, experiment or preset is an error
that names the command producing it (exit code 1)::

    python -m ppps_bench.report --cells paper tracker --name paper_reproduction
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ppps_bench import paper
from ppps_bench.axes import DRIVES, POSE_AXES
from ppps_bench.config import default_tracking_uri
from ppps_bench.kinematics.mechanism import JOINT_AXES, Mechanism
from ppps_bench.kinematics.sensitivity import sensitivity_poses, sensitivity_study
from ppps_bench.kinematics.structural_errors import BLOCKS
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
from ppps_bench.report.runs import (
    METAHEURISTIC_MODELS,
    REFERENCE_MODEL,
    Artifacts,
    ReportError,
    RunRecord,
    find_group,
    group_by_model,
    latest_per_seed,
    load_runs,
    open_store,
)
from ppps_bench.report.tables import (
    AXIS_SYMBOLS,
    TABLE2_TOLERANCE_MM,
    eps_table,
    fmt,
    headline_table,
    median_iqr,
    metric_values,
    paper_agreement_statement,
    pose_text,
    ranking_statement,
    smallest_p,
    table2_entries,
    wilcoxon_table,
)

MAX_REPORT_BYTES = 5 * 1024 * 1024
NO_COMPENSATION = "NoCompensation"


@dataclass(frozen=True)
class Preset:
    """The runs of one error preset, newest per (model, seed), grouped by model."""

    name: str
    groups: dict[str, list[RunRecord]]
    dropped: int

    @property
    def runs(self) -> list[RunRecord]:
        return [run for runs in self.groups.values() for run in runs]

    @property
    def reference(self) -> str | None:
        """Label of the WOA-RBF group, the reference of the paired tests."""
        return find_group(self.groups, REFERENCE_MODEL)

    def has_none(self) -> bool:
        """Whether a "no compensation" group is present."""
        return find_group(self.groups, NO_COMPENSATION) is not None

    def compensating(self) -> dict[str, list[RunRecord]]:
        """Groups except "no compensation" (whose after equals its before)."""
        return {k: v for k, v in self.groups.items() if v[0].model != NO_COMPENSATION}


# ---------------------------------------------------------------- loading
def load_presets(
    client: object, uri: str, experiment_name: str, run_experiment: str, cells: Sequence[str]
) -> list[Preset]:
    """One :class:`Preset` per name; every missing preset is reported in one error."""
    presets, problems = [], []
    for name in cells:
        try:
            runs = load_runs(client, experiment_name, run_experiment, name, uri)
        except ReportError as exc:
            problems.append(str(exc))
            continue
        kept, dropped = latest_per_seed(runs)
        presets.append(Preset(name, group_by_model(kept), dropped))
    if problems:
        raise ReportError("\n".join(problems))
    return presets


def distinct(runs: Sequence[RunRecord], key: str) -> str:
    """The distinct values of param ``key`` over ``runs`` (``?`` if none logged it)."""
    values = sorted({run.params.get(key, "?") for run in runs})
    return ", ".join(values)


def seed_text(seeds: Sequence[int]) -> str:
    """``0–9 (10 seeds)`` for a contiguous range, else the list."""
    seeds = sorted(seeds)
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"{seeds[0]}–{seeds[-1]} ({len(seeds)} seeds)"
    return f"{', '.join(map(str, seeds))} ({len(seeds)} seed{'s' * (len(seeds) != 1)})"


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
        f"{total} entries agree with the paper's printed values to ±{TABLE2_TOLERANCE_MM} mm "
        f"(shown once); the {n_bad} in bold (**ours** ≠ paper) do not. "
        "Reasons (DESIGN.md §2):",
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
    """Preset, runs, seeds, dataset, trajectory, optimizer settings and git commits."""
    runs = preset.runs
    seeds = {label: [r.seed for r in g] for label, g in preset.groups.items()}
    same = len({tuple(s) for s in seeds.values()}) == 1
    seed_line = (
        seed_text(next(iter(seeds.values())))
        if same
        else "; ".join(f"{k}: {seed_text(v)}" for k, v in seeds.items())
    )
    n, n_train = distinct(runs, "dataset.n"), distinct(runs, "dataset.n_train")
    try:
        n_test = str(int(n) - int(n_train))
    except ValueError:
        n_test = "?"
    meta = [r for r in runs if r.model in METAHEURISTIC_MODELS]
    commits = sorted({(r.tags.get("git_commit", "?"), r.tags.get("git_dirty", "?")) for r in runs})
    items = {
        "cell preset": f"`{preset.name}`",
        "runs": f"{len(runs)} FINISHED multirun children"
        + (
            f" ({preset.dropped} older duplicates of a model/seed ignored)"
            if preset.dropped
            else ""
        ),
        "models": ", ".join(f"{k} (`{v[0].model_config}`)" for k, v in preset.groups.items()),
        "seeds": seed_line,
        "dataset": f"n = {n} poses, split {n_train} train / {n_test} test, input "
        f"{distinct(runs, 'dataset.input')}, sampler {distinct(runs, 'dataset.sampler')} "
        f"(paper: {paper.PAPER_DATASET['n_poses']}, {paper.PAPER_DATASET['n_train']} / "
        f"{paper.PAPER_DATASET['n_test']})",
        "verification trajectory": f"{distinct(runs, 'trajectory.kind')}, "
        f"{distinct(runs, 'trajectory.n')} poses",
        "git commit(s)": ", ".join(f"`{c[:10]}` (dirty: {d})" for c, d in commits),
    }
    if meta:
        items["PSO/WOA settings"] = (
            f"population {distinct(meta, 'model.population_size')}, "
            f"{distinct(meta, 'model.max_iter')} iterations, tol {distinct(meta, 'model.tol')}, "
            f"{distinct(meta, 'model.n_centers')} centres, fitness "
            f"{distinct(meta, 'model.fitness')} (paper: population "
            f"{paper.PAPER_OPTIMIZER['population_size']}, {paper.PAPER_OPTIMIZER['max_iter']} "
            f"iterations, tol {paper.PAPER_OPTIMIZER['tol']:g})"
        )
    return md.bullets(items)


def results_section(preset: Preset) -> str:
    """Headline table, the paper-agreement and ranking sentences, the Wilcoxon table."""
    header, rows = headline_table(preset.groups)
    parts = [
        "### Headline numbers",
        "Median [IQR] over seeds of the logged metrics on the verification trajectory; the "
        "paper's values are for WOA-RBF (§6.2, abstract).",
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
        f"of {ref} minus each other model; Δ = median paired difference (positive improvement "
        "Δ and negative error Δ favour WOA-RBF). With n pairs the smallest possible p is "
        f"2/2^n ({fmt(smallest_p(min_pairs), '.3g')} for the {min_pairs} pairs here).",
        md.table(header, rows),
    ]
    return "\n\n".join(parts)


def padded(curves: Sequence[np.ndarray]) -> np.ndarray:
    """Stack best-so-far curves, extending early-stopped ones with their last value."""
    length = max(len(c) for c in curves)
    return np.vstack([np.pad(c, (0, length - len(c)), mode="edge") for c in curves])


def convergence_section(preset: Preset, artifacts: Artifacts, out: Path) -> str:
    """Fig. 11 from the logged ``fit/best_fitness`` histories of PSO-/WOA-RBF."""
    title = "Fig. 11: convergence of PSO and WOA"
    meta = [r for r in preset.runs if r.model in METAHEURISTIC_MODELS]
    curves = {}
    for label, runs in preset.groups.items():
        if runs[0].model in METAHEURISTIC_MODELS:
            logged = [c for c in (artifacts.curve(r, "fit/best_fitness") for r in runs) if c.size]
            if logged:
                curves[label] = padded(logged)
    if not curves:
        return f"{title}: no PSO-/WOA-RBF run logged `fit/best_fitness`; figure skipped."
    filename = f"{preset.name}_fig11_convergence.png"
    convergence_figure(curves, "", out / filename)
    counts = ", ".join(f"{k}: {v.shape[0]} seeds" for k, v in curves.items())
    caption = (
        "Best fitness (MSE, Eq. 19, of the standardized drive errors; fitness set "
        f"`{distinct(meta, 'model.fitness')}`) per iteration, median and IQR band over "
        f"seeds ({counts}), from the logged `fit/best_fitness` curves. Runs that stopped early "
        "at the tolerance are extended with their final value."
    )
    return md.figure(filename, title, caption)


def prediction_section(preset: Preset, artifacts: Artifacts, out: Path) -> str:
    """Fig. 12 (ε box plots from ``test_predictions.csv``) and the logged ε table."""
    title = "Fig. 12: drive-error prediction deviation ε"
    eps = {}
    reference = "true"
    for label, runs in preset.groups.items():
        frames = [artifacts.csv(r, "test_predictions.csv") for r in runs]
        # the noise-free drive error where runs logged it, else the measured target
        reference = "exact" if all("exact_dx1" in f for f in frames) else "true"
        eps[label] = np.vstack(
            [
                np.abs(
                    f[[f"pred_{d}" for d in DRIVES]].to_numpy()
                    - f[[f"{reference}_{d}" for d in DRIVES]].to_numpy()
                )
                for f in frames
            ]
        )
    filename = f"{preset.name}_fig12_prediction_deviation.png"
    eps_boxplot_figure(eps, out / filename)
    n_samples = ", ".join(f"{k}: {v.shape[0]}" for k, v in eps.items())
    caption = (
        "ε = |Δd_hat − Δd| per drive on the test split (`test_predictions.csv`), with Δd "
        + (
            "the noise-free drive error at the test inputs (the measured targets also carry "
            "tracker noise, which no model should learn)"
            if reference == "exact"
            else "the measured target"
        )
        + ", pooled over "
        f"seeds (samples: {n_samples}); boxes: quartiles, whiskers: 1.5 IQR, log scale "
        f"(values below {EPS_FLOOR_MM:g} mm drawn at {EPS_FLOOR_MM:g})."
    )
    if preset.has_none():
        caption += " For no compensation, ε is the drive error itself: the scale to learn."
    header, rows = eps_table(preset.groups)
    return "\n\n".join(
        [
            md.figure(filename, title, caption),
            "Median over seeds of the logged `prediction/eps_mean_{k}` / `prediction/eps_max_{k}` "
            "[mm]:",
            md.table(header, rows),
        ]
    )


def representative_seed(preset: Preset, groups: dict[str, list[RunRecord]]) -> int | None:
    """The seed common to ``groups`` whose WOA-RBF (else first model) mean pose improvement
    is closest to that model's median (lowest such seed on ties)."""
    common = set.intersection(*({r.seed for r in g} for g in groups.values()))
    if not common:
        return None
    ref = groups[preset.reference] if preset.reference in groups else next(iter(groups.values()))
    key = "improvement/mean_pose_pct"
    median = median_iqr(metric_values(ref, key))[0]
    candidates = [r for r in ref if r.seed in common]
    if not np.isfinite(median):
        return min(common)
    return min(candidates, key=lambda r: (abs(r.metrics.get(key, np.inf) - median), r.seed)).seed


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
    trajectory_error_figure(before, afters, "", out / filename)
    ref = preset.reference if preset.reference in groups else next(iter(groups))
    caption = (
        f"|Reached − target| per axis (x, y, z in mm; α, β, γ in degrees, log scale) along the "
        f"{len(before)} trajectory poses for seed {seed}, the seed whose {ref} mean pose "
        "improvement is closest to its median over seeds; grey: before compensation. "
        + (
            "The before curve is the same for every model of this seed."
            if same
            else "Warning: the before curves of the models differ for this seed."
        )
        + (
            " No compensation is left out (its after is its before)."
            if groups is not preset.groups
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
    """Everything for one error preset."""
    parts = [
        f"## Cell preset `{preset.name}`",
        provenance(preset),
        results_section(preset),
        "### Figures",
        convergence_section(preset, artifacts, out),
        prediction_section(preset, artifacts, out),
        trajectory_section(preset, artifacts, out),
        error_bars_section(preset, out),
    ]
    return "\n\n".join(parts)


# ---------------------------------------------------------------- the report
def portable_uri(uri: str) -> str:
    """A SQLite URI under the project root, written relative to it (no machine paths)."""
    root = os.getcwd().rstrip("/") + "/"
    prefix = "sqlite:///"
    if uri.startswith(prefix) and uri[len(prefix) :].startswith(root):
        return prefix + uri[len(prefix) + len(root) :]
    return uri


def header_section(args: argparse.Namespace, presets: Sequence[Preset]) -> str:
    """Title, sources and what is computed here versus read from the runs."""
    uri = portable_uri(args.tracking_uri)
    command = (
        f"python -m ppps_bench.report --tracking-uri {uri} "
        f"--experiment-name {args.experiment_name} --run-experiment {args.run_experiment} "
        f"--cells {' '.join(args.cells)} --name {args.name}"
    )
    return "\n\n".join(
        [
            "# Reproduction of Shen et al. 2024: WOA-RBF pose-error compensation of a 4-PPPS "
            "parallel mechanism",
            f"Runs: MLflow experiment `{args.experiment_name}` in `{uri}`, tag "
            f"`experiment={args.run_experiment}`, FINISHED multirun children only; error presets "
            + ", ".join(f"`{p.name}`" for p in presets)
            + ". Table 2 and Figs. 4–5 are computed here from the nominal mechanism (no run "
            "logs them); every other number and figure is a statistic of what the runs logged.",
            "Regenerate the runs and this report: `experiments/reproduce_paper.sh`; the report "
            f"alone: `{command}` (paths relative to the project root).",
        ]
    )


def prepare_output(directory: Path) -> None:
    """Create ``directory`` and remove a previous report's ``index.md`` and PNGs from it."""
    directory.mkdir(parents=True, exist_ok=True)
    for old in [*directory.glob("*.png"), directory / "index.md"]:
        old.unlink(missing_ok=True)


def build_report(args: argparse.Namespace) -> Path:
    """Write ``<out>/<name>/index.md`` and its figures; returns the index path."""
    client = open_store(args.tracking_uri)
    presets = load_presets(
        client, args.tracking_uri, args.experiment_name, args.run_experiment, args.cells
    )
    out = Path(args.out) / args.name
    prepare_output(out)
    sections = [header_section(args, presets), table2_section(), sensitivity_section(out)]
    with Artifacts(client) as artifacts:
        sections += [preset_section(p, artifacts, out) for p in presets]
    index = out / "index.md"
    index.write_text("\n\n".join(sections) + "\n", encoding="utf-8")
    size = sum(f.stat().st_size for f in out.iterdir() if f.is_file())
    if size > MAX_REPORT_BYTES:
        print(f"warning: report is {size / 1e6:.1f} MB (limit 5 MB)", file=sys.stderr)
    return index


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command-line options (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m ppps_bench.report",
        description="Build the paper-reproduction report from tracked MLflow runs.",
    )
    parser.add_argument(
        "--tracking-uri",
        default=None,
        help="MLflow store (default: the CLI's, tracking.uri of the composed config)",
    )
    parser.add_argument("--experiment-name", default="ppps-bench", help="MLflow experiment")
    parser.add_argument(
        "--run-experiment", default="paper_comparison", help="`experiment` tag of the runs"
    )
    parser.add_argument(
        "--cells", nargs="+", default=["paper", "tracker"], help="cell presets, one section each"
    )
    parser.add_argument("--name", default="paper_reproduction", help="report folder name")
    parser.add_argument("--out", default="reports", help="parent folder of the report")
    args = parser.parse_args(argv)
    if args.tracking_uri is None:
        args.tracking_uri = default_tracking_uri()
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Build the report; print where it is, or why not (exit code 1)."""
    args = parse_args(argv)
    try:
        index = build_report(args)
    except ReportError as exc:
        print(f"ppps-bench report: {exc}", file=sys.stderr)
        return 1
    print(f"report written to {index}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
