"""``python -m ppps_bench.design``: the poses to measure, as a CSV a technician drives through.

    python -m ppps_bench.design --cell tracker --n 125 --criterion d_optimal \\
        --candidates 3000 --seed 0 --out poses.csv [--region region.csv] \\
        [--candidates-csv file.csv] [--force]

Writes ``x,y,z,alpha,beta,gamma`` (mm, deg) in the driving order of :mod:`.order`, atomically,
and prints the design's criteria beside a seeded uniform design of the same n. Bad input is
refused before any work: exit 2 and one line naming the option and its allowed values.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from ppps_bench.design.criteria import CRITERION_KEYS
from ppps_bench.design.exchange import CRITERIA

PROG = "python -m ppps_bench.design"


class _Refusal(Exception):
    """Bad input, in one line; exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _Refusal(message)


def _int(option: str, text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = low - 1
    if value < low:
        raise _Refusal(f"{option} must be an integer >= {low}, got {text!r}")
    return value


def _poses(option: str, path: str | None) -> np.ndarray | None:
    from ppps_bench.csv_io import FileFormatError
    from ppps_bench.kinematics.trajectories import load_csv

    if path is None:
        return None
    try:
        return load_csv(path)
    except (FileFormatError, OSError, ValueError) as exc:
        text = str(exc).strip().splitlines()
        raise _Refusal(
            f"{option} {path}: {text[0] if text else type(exc).__name__} "
            "(want a CSV with header x,y,z,alpha,beta,gamma in mm / deg)"
        ) from None


def _save_atomic(path: Path, poses: np.ndarray) -> None:
    from ppps_bench.files import atomic_write
    from ppps_bench.kinematics.trajectories import save_csv

    atomic_write(path, lambda tmp: save_csv(tmp, poses))


def main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(prog=PROG, description="The poses to measure on a cell, in a safe order.")
    parser.add_argument("--cell", default="tracker", help="a preset of conf/cell/")
    parser.add_argument("--n", required=True, help="poses to choose")
    parser.add_argument("--criterion", default="d_optimal", help=" | ".join(CRITERIA))
    parser.add_argument("--candidates", default="3000", help="reachable candidate poses to draw")
    parser.add_argument(
        "--seed",
        default="0",
        help="the design's seed, dataset.design_seed (an integer >= 0; 0: the poses the "
        "experiments measure)",
    )
    parser.add_argument("--out", required=True, help="CSV of the ordered poses to write")
    parser.add_argument("--region", default=None, help="CSV of the operating region's poses")
    parser.add_argument("--candidates-csv", default=None, help="CSV of candidate poses")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    try:
        args = parser.parse_args(argv)
        result = _run(args)
    except _Refusal as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    plan, out = result
    print(
        f"wrote {len(plan.poses)} poses to {out} ({plan.design.criterion}, "
        f"{plan.design.exchanges} exchanges; path {plan.route.length_mm:.1f} mm of drive "
        f"travel from home, nearest neighbour {plan.route.nearest_neighbour_mm:.1f} mm; "
        f"{plan.route.legs_outside} legs leave the limits between poses)"
    )
    if plan.dropped:
        print(f"{plan.dropped} candidate rows outside the limits were dropped")
    print(f"{'criterion':<10} {'design':>14} {'uniform':>14}")
    for key in CRITERION_KEYS:
        print(f"{key:<10} {plan.criteria[key]:>14.6g} {plan.uniform_criteria[key]:>14.6g}")
    return 0


def _run(args: argparse.Namespace) -> tuple:
    from ppps_bench.simulation.presets import preset_names

    names = preset_names()
    if args.cell not in names:
        raise _Refusal(f"--cell must be one of {', '.join(names)}, got {args.cell!r}")
    if args.criterion not in CRITERIA:
        raise _Refusal(f"--criterion must be one of {', '.join(CRITERIA)}, got {args.criterion!r}")
    n = _int("--n", args.n, 1)
    n_candidates = _int("--candidates", args.candidates, 2)
    seed = _int("--seed", args.seed, 0)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise _Refusal(f"--out {out} exists: pass --force to replace it")
    if not out.parent.is_dir():
        raise _Refusal(f"--out {out}: the folder {out.parent} does not exist")
    candidates = _poses("--candidates-csv", args.candidates_csv)
    available = n_candidates if candidates is None else len(candidates)
    if n > available:
        what = "--candidates" if candidates is None else "the rows of --candidates-csv"
        raise _Refusal(f"--n {n} exceeds {what} ({available}): need 1 <= --n <= {available}")
    region = _poses("--region", args.region)
    from ppps_bench.design.plan import plan

    try:
        result = plan(args.cell, n, args.criterion, n_candidates, seed, region, candidates)
    except ValueError as exc:
        raise _Refusal(str(exc).strip().splitlines()[0]) from None
    _save_atomic(out, result.poses)
    return result, out
