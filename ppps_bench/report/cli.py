"""``python -m ppps_bench.report``: build a report from the runs of one sweep per cell preset.

Kinds: ``paper`` (:mod:`.paper_reproduction`, MLflow experiment ``paper_comparison`` by default),
``benchmark`` (:mod:`.benchmark`, experiments ``benchmark`` and ``learning_curve``) and
``stress`` (:mod:`.stress`, experiment ``stress``); the kind follows from ``--experiment
benchmark`` or ``stress`` unless ``--kind`` is given. The runs are the
FINISHED children of the sweeps named by ``--sweep`` or ``--parent-run-id``; without them each
cell preset must have exactly one sweep, else the command lists the candidates and exits 1
(it never mixes sweeps silently). A missing store, experiment or preset is an error that names
the command producing it (exit code 1).

Benchmark only: ``--references`` declares the reference methods, ``--margin-floor-fraction``
and ``--margin-um`` the margin of practical equivalence (:class:`.benchmark.ReportOptions`).

The report goes to ``<out>/<name>/`` (``index.md``, PNGs with an SVG beside each, and
``runs.csv``, one row per run; ``learning_curve_runs.csv`` too for a benchmark): by default
``outputs/reports/<experiment>-<sweep_id>/`` under the working directory, never the committed
``reports/``; ``--out reports --name paper_reproduction`` writes the committed one. The report
is built in a temporary folder beside it and swapped in at the end (:func:`staged`), so an
error, Ctrl-C or SIGTERM mid-build leaves the previous report as it was::

    python -m ppps_bench.report --sweep 2026-01-01_10-00-00_1234
    python -m ppps_bench.report --experiment benchmark
    python -m ppps_bench.report --cells paper tracker --out reports --name paper_reproduction
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import signal
import stat
import sys
import tempfile
from collections.abc import Callable, Hashable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from ppps_bench.config import default_tracking_uri
from ppps_bench.report.runs import (
    ReportError,
    RunRecord,
    Selection,
    load_experiment,
    open_store,
    select_runs,
)

#: the default parent folder of a report, relative to the working directory
DEFAULT_OUT = "outputs/reports"
#: the MLflow experiment each kind reads by default
DEFAULT_EXPERIMENT = {"paper": "paper_comparison", "benchmark": "benchmark", "stress": "stress"}
DEFAULT_LEARNING_CURVE = "learning_curve"
DEFAULT_DESIGN_CURVE = "design_curve"
#: files of a report that every build writes anew (with its PNGs, SVGs and ``*runs.csv``
#: tables): never carried over
REGENERATED = ("index.md",)
#: a report (index.md and PNGs) above this size is warned about
MAX_REPORT_BYTES = 5 * 1024 * 1024


class BadOption(ReportError):
    """An option the selected runs refute (exit code 2, one line naming the allowed values)."""


def check_references(references: Sequence[str], runs: Sequence[RunRecord]) -> None:
    """:class:`BadOption` if a named reference is a model config no selected run has (a
    default one may be absent from a sweep: the report says so per cell)."""
    configs = sorted({r.model_config for r in runs})
    missing = [c for c in references if c not in configs]
    if missing:
        raise BadOption(
            f"--references: {', '.join(missing)} ran in none of the selected runs; allowed "
            f"model configs: {', '.join(configs)}"
        )


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command-line options (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m ppps_bench.report",
        description="Build a report (paper reproduction or benchmark) from tracked MLflow runs.",
    )
    parser.add_argument(
        "--kind",
        choices=tuple(DEFAULT_EXPERIMENT),
        default=None,
        help="report kind (default: benchmark or stress for --experiment benchmark or stress, "
        "else paper)",
    )
    parser.add_argument(
        "--tracking-uri",
        default=None,
        help="MLflow store (default: the CLI's, tracking.uri of the composed config)",
    )
    parser.add_argument(
        "--experiment",
        "--experiment-name",
        "--run-experiment",
        dest="experiment",
        default=None,
        help="MLflow experiment (= the runs' experiment name; default: paper_comparison, or "
        "benchmark for --kind benchmark)",
    )
    parser.add_argument(
        "--cells",
        nargs="+",
        default=None,
        help="cell presets, one section each (default: every cell of the chosen sweeps)",
    )
    pick = parser.add_mutually_exclusive_group()
    pick.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="SWEEP_ID",
        help="use the children of this sweep (the sweep_id tag; repeatable)",
    )
    pick.add_argument(
        "--parent-run-id",
        action="append",
        default=[],
        metavar="ID",
        help="use the children of this parent run (repeatable)",
    )
    parser.add_argument(
        "--learning-curve-experiment",
        default=DEFAULT_LEARNING_CURVE,
        help="benchmark only: the MLflow experiment of the learning-curve runs",
    )
    parser.add_argument(
        "--learning-curve-tracking-uri",
        default=None,
        help="benchmark only: the MLflow store of the learning-curve runs (default: "
        "--tracking-uri)",
    )
    parser.add_argument(
        "--learning-curve-sweep",
        action="append",
        default=[],
        metavar="SWEEP_ID",
        help="benchmark only: the learning-curve sweep (repeatable; default: the only one)",
    )
    parser.add_argument(
        "--design-curve-experiment",
        default=DEFAULT_DESIGN_CURVE,
        help="benchmark only: the MLflow experiment of the design-curve runs "
        "(+experiment=design_curve)",
    )
    parser.add_argument(
        "--design-curve-tracking-uri",
        default=None,
        help="benchmark only: the MLflow store of the design-curve runs (default: --tracking-uri)",
    )
    parser.add_argument(
        "--design-curve-sweep",
        action="append",
        default=[],
        metavar="SWEEP_ID",
        help="benchmark only: the design-curve sweep (repeatable; default: the only one)",
    )
    from ppps_bench.report.benchmark import (
        DEFAULT_MARGIN_FLOOR_FRACTION,
        DEFAULT_MARGIN_MM,
        DEFAULT_REFERENCES,
    )

    parser.add_argument(
        "--references",
        nargs="+",
        default=None,
        metavar="MODEL_CONFIG",
        help="benchmark only: the declared reference methods (model configs, unguarded) every "
        f"other method is tested against (default: {' '.join(DEFAULT_REFERENCES)})",
    )
    parser.add_argument(
        "--margin-floor-fraction",
        type=float,
        default=DEFAULT_MARGIN_FLOOR_FRACTION,
        help="benchmark only: the margin of practical equivalence as a fraction of the cell's "
        f"median noise floor (default: {DEFAULT_MARGIN_FLOOR_FRACTION:g})",
    )
    parser.add_argument(
        "--margin-um",
        type=float,
        default=DEFAULT_MARGIN_MM * 1000.0,
        help="benchmark only: the margin of practical equivalence in µm on a cell whose noise "
        f"floor is 0 (default: {DEFAULT_MARGIN_MM * 1000.0:g})",
    )
    parser.add_argument(
        "--name", default=None, help="report folder name (default: <experiment>-<sweep_id>)"
    )
    parser.add_argument(
        "--out", default=DEFAULT_OUT, help=f"parent folder of the report (default: {DEFAULT_OUT})"
    )
    args = parser.parse_args(argv)
    args.references_named = args.references is not None  # named ones must exist in the runs
    if args.references is None:
        args.references = list(DEFAULT_REFERENCES)
    for option in ("margin_floor_fraction", "margin_um"):
        value = getattr(args, option)
        if not (value > 0 and value < float("inf")):
            parser.error(f"--{option.replace('_', '-')}: must be a positive number, got {value}")
    if args.kind is None:
        kinds = {experiment: kind for kind, experiment in DEFAULT_EXPERIMENT.items()}
        args.kind = kinds.get(args.experiment, "paper") if args.experiment else "paper"
    if args.experiment is None:
        args.experiment = DEFAULT_EXPERIMENT[args.kind]
    if args.tracking_uri is None:
        args.tracking_uri = default_tracking_uri()
    return args


def portable(text: str) -> str:
    """A path or SQLite URI under the working directory, written relative to it."""
    root = os.getcwd().rstrip("/") + "/"
    prefix = "sqlite:///" if text.startswith("sqlite:///") else ""
    path = text[len(prefix) :]
    if path.startswith(root):
        return prefix + path[len(root) :]
    return text


def default_name(selection: Selection) -> str:
    """``<experiment>-<sweep_id>`` (every sweep id, sorted, when several)."""
    return "-".join([selection.experiment, *sorted(selection.sweep_ids)])


def regenerate_command(
    args: argparse.Namespace,
    selection: Selection,
    learning_curve: Selection | None,
    design_curve: Selection | None = None,
) -> str:
    """The exact command that rebuilds this report from the same sweeps into the same folder."""
    parts = [
        "--kind",
        args.kind,
        "--tracking-uri",
        portable(args.tracking_uri),
        "--experiment",
        selection.experiment,
        "--cells",
        *selection.cells,
        *selection.options(),
    ]
    if args.kind == "benchmark":
        from ppps_bench.report.benchmark import DEFAULT_MARGIN_FLOOR_FRACTION, DEFAULT_MARGIN_MM

        if getattr(args, "references_named", False):
            parts += ["--references", *args.references]
        if args.margin_floor_fraction != DEFAULT_MARGIN_FLOOR_FRACTION:
            parts += ["--margin-floor-fraction", f"{args.margin_floor_fraction:g}"]
        if args.margin_um != DEFAULT_MARGIN_MM * 1000.0:
            parts += ["--margin-um", f"{args.margin_um:g}"]
    if args.kind == "benchmark" and learning_curve is not None:
        if args.learning_curve_tracking_uri not in (None, args.tracking_uri):
            parts += ["--learning-curve-tracking-uri", portable(args.learning_curve_tracking_uri)]
        parts += ["--learning-curve-experiment", learning_curve.experiment]
        parts += [x for s in learning_curve.sweeps for x in ("--learning-curve-sweep", s.sweep_id)]
    if args.kind == "benchmark" and design_curve is not None:
        if args.design_curve_tracking_uri not in (None, args.tracking_uri):
            parts += ["--design-curve-tracking-uri", portable(args.design_curve_tracking_uri)]
        parts += ["--design-curve-experiment", design_curve.experiment]
        parts += [x for s in design_curve.sweeps for x in ("--design-curve-sweep", s.sweep_id)]
    if portable(str(args.out)) != DEFAULT_OUT:
        parts += ["--out", portable(str(args.out))]
    if args.name:
        parts += ["--name", args.name]
    return "python -m ppps_bench.report " + " ".join(shlex.quote(p) for p in parts)


def learning_curve_unit(run: RunRecord) -> tuple[str, str, str, int, int]:
    """What must be unique among learning-curve runs: cell, model config, guard, n_train,
    seed."""
    return (run.cell, *run.variant, run.n_train, run.seed)


def select_companion(
    client: object,
    args: argparse.Namespace,
    name: str,
    unit: Callable[[RunRecord], tuple[Hashable, ...]],
) -> tuple[Selection | None, str | None]:
    """The selection of a benchmark report's companion experiment ``name`` (``learning_curve``
    or ``design_curve``: the options ``--<name>-experiment``, ``--<name>-sweep`` and
    ``--<name>-tracking-uri``), or ``None`` and why (no such experiment, and no sweep of it
    asked for)."""
    uri = getattr(args, f"{name}_tracking_uri") or args.tracking_uri
    experiment, sweeps = getattr(args, f"{name}_experiment"), getattr(args, f"{name}_sweep")
    try:
        store = client if uri == args.tracking_uri else open_store(uri)
        children, parents = load_experiment(store, experiment, uri)
    except ReportError as exc:
        if sweeps:
            raise
        return None, str(exc)
    what = name.replace("_", " ")
    return (
        select_runs(children, parents, experiment=experiment, sweeps=sweeps, unit=unit, what=what),
        None,
    )


def select_learning_curve(
    client: object, args: argparse.Namespace
) -> tuple[Selection | None, str | None]:
    """The learning-curve selection, or ``None`` and why (no such experiment, and none asked)."""
    return select_companion(client, args, "learning_curve", learning_curve_unit)


def select_design_curve(
    client: object, args: argparse.Namespace
) -> tuple[Selection | None, str | None]:
    """The design-curve selection, or ``None`` and why (no such experiment, and none asked)."""
    from ppps_bench.report.design_curve import design_unit

    return select_companion(client, args, "design_curve", design_unit)


def _stage_name(out: Path, role: str) -> str:
    """The prefix of a temporary sibling of ``out``: ``.<name>.<pid>.<role>-``."""
    return f".{out.name}.{os.getpid()}.{role}-"


def _remove_orphans(out: Path) -> None:
    """Delete the temporary siblings of ``out`` left by a killed build (their process is
    gone); an aside report whose swap was cut between its two renames is put back first."""
    prefix = f".{out.name}."
    for orphan in sorted(p for p in out.parent.iterdir() if p.name.startswith(prefix)):
        pid, _, role = orphan.name[len(prefix) :].partition(".")
        if not pid.isdigit() or not role.startswith(("new-", "old-")):
            continue
        try:
            os.kill(int(pid), 0)
            continue  # its build is still running
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # another user's live process
        if role.startswith("old-") and not out.exists():
            orphan.rename(out)
        else:
            shutil.rmtree(orphan, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _swap(new: Path, out: Path) -> None:
    """Put folder ``new`` in the place of ``out``: the old one aside, the new one in, the old
    one deleted (renames on one file system: no half-written report is ever at ``out``)."""
    if not out.exists():
        new.rename(out)
        return
    old = Path(tempfile.mkdtemp(dir=out.parent, prefix=_stage_name(out, "old")))
    out.rename(old)  # onto the empty folder just made: a unique free name
    try:
        new.rename(out)
    except BaseException:
        old.rename(out)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def staged(out: Path) -> Iterator[Path]:
    """A fresh folder beside ``out`` to build a report in, swapped in for ``out`` on success.

    On an error or a signal (:func:`signals_as_exit`) the folder is deleted and ``out`` is left
    untouched. Files of the previous report other than :data:`REGENERATED`, PNGs, SVGs and
    ``*runs.csv`` are carried over.
    """
    if out.exists() and not out.is_dir():
        raise ReportError(f"{out} is a file, not a report folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_orphans(out)
    work = Path(tempfile.mkdtemp(dir=out.parent, prefix=_stage_name(out, "new")))
    try:  # mkdtemp makes it private: give it the old report's mode, or the usual one
        work.chmod(stat.S_IMODE(out.stat().st_mode) if out.is_dir() else 0o777 & ~_umask())
        yield work
        for entry in out.iterdir() if out.is_dir() else ():
            if entry.name in REGENERATED or entry.suffix in (".png", ".svg"):
                continue
            if entry.name.endswith("runs.csv"):
                continue
            if (work / entry.name).exists():
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.copytree(entry, work / entry.name, symlinks=True)
            else:
                shutil.copy2(entry, work / entry.name, follow_symlinks=False)
        _swap(work, out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


@contextmanager
def signals_as_exit() -> Iterator[None]:
    """SIGTERM and SIGHUP raise ``SystemExit(128 + signal)`` (the shell's exit code) instead
    of ending the process at once, so cleanup (:func:`staged`) runs; Ctrl-C already does.
    A no-op outside the main thread, where handlers cannot be set."""
    previous = {}
    try:
        for sig in (signal.SIGTERM, signal.SIGHUP):
            previous[sig] = signal.signal(sig, _exit_on_signal)
    except ValueError:
        pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _exit_on_signal(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def build(args: argparse.Namespace) -> Path:
    """Select the runs, write ``<out>/<name>/index.md`` and its figures; the index path."""
    client = open_store(args.tracking_uri)
    children, parents = load_experiment(client, args.experiment, args.tracking_uri)
    if args.kind == "stress":
        from ppps_bench.report.stress import stress_unit

        unit = {"unit": stress_unit}
    else:
        unit = {}
    selection = select_runs(
        children,
        parents,
        experiment=args.experiment,
        cells=args.cells,
        sweeps=args.sweep,
        parent_ids=args.parent_run_id,
        **unit,
    )
    if args.kind == "benchmark" and selection is not None and args.references_named:
        check_references(args.references, selection.runs)
    learning_curve, missing = (
        select_learning_curve(client, args) if args.kind == "benchmark" else (None, None)
    )
    design_curve, design_missing = (
        select_design_curve(client, args) if args.kind == "benchmark" else (None, None)
    )
    out = Path(args.out) / (args.name or default_name(selection))
    command = regenerate_command(args, selection, learning_curve, design_curve)
    uri = portable(args.tracking_uri)
    with signals_as_exit(), staged(out) as work:
        if args.kind == "benchmark":
            from ppps_bench.report import benchmark

            options = benchmark.ReportOptions(
                tuple(args.references), args.margin_floor_fraction, args.margin_um / 1000.0
            )
            sections = benchmark.build_report(
                client,
                selection,
                learning_curve,
                missing,
                work,
                uri,
                command,
                options,
                design=(design_curve, design_missing),
            )
        elif args.kind == "stress":
            from ppps_bench.report import stress

            sections = stress.build_report(client, selection, work, uri, command)
        else:
            from ppps_bench.report import paper_reproduction

            sections = paper_reproduction.build_report(client, selection, work, uri, command)
            if selection is not None:
                from ppps_bench.report.benchmark import RUNS_CSV, runs_table, write_runs_table

                table = runs_table({selection.experiment: selection.runs}, metrics=None)
                write_runs_table(table, work / RUNS_CSV)
        (work / "index.md").write_text("\n\n".join(sections) + "\n", encoding="utf-8")
    index = out / "index.md"
    size = sum(f.stat().st_size for f in out.iterdir() if f.is_file())
    if size > MAX_REPORT_BYTES:
        print(f"warning: report is {size / 1e6:.1f} MB (limit 5 MB)", file=sys.stderr)
    return index


def main(argv: Sequence[str] | None = None) -> int:
    """Build the report; print where it is, or why not (exit code 1)."""
    args = parse_args(argv)
    try:
        index = build(args)
    except BadOption as exc:
        print(f"ppps-bench report: {exc}", file=sys.stderr)
        return 2
    except ReportError as exc:
        print(f"ppps-bench report: {exc}", file=sys.stderr)
        return 1
    print(f"report written to {index}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
