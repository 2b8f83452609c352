"""Fit time and compensation quality of every model on the simulated cells (paper §6).

Usage::

    python experiments/bench_models.py [--seeds 10] [--cells paper tracker]
        [--models rbf pso_rbf woa_rbf ...] [--quick] [--jobs 1]
        [--out experiments/results/models] [--replot]

Every (cell, seed, model) is one run of the single pipeline
(:func:`ppps_bench.pipeline.experiment.run_config`) on the composed config
``cell=<cell> seed=<seed> <model overrides> tracking=off``: exactly what
``python -m ppps_bench`` runs, with the same dataset, trajectory and limit modes. Models are the
named configs of ``conf/model/`` plus ``woa_rbf_val`` (WOA-RBF with the fitness on an inner
20 % validation split). ``--quick`` runs ``+experiment=smoke`` (small data, small models) on 2
seeds. ``fit_seconds`` is the wall time of ``fit`` in the worker process; with ``--jobs 2`` two
fits share the two cores.

Writes ``models.json`` (every record plus the summary), ``models.csv`` (one row per
cell x seed x model), ``summary.md`` (median [IQR] tables) and ``improvement.png``;
``--replot`` rebuilds the last two from ``models.json`` without fitting anything.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from ppps_bench import paper
from ppps_bench.config import conf_options

PAPER_MEAN_POSE_PCT = paper.PAPER_RESULTS["improvement/mean_pose_pct"]
PAPER_POSITION_MM = (
    paper.PAPER_RESULTS["before/mean_position_error_mm"],
    paper.PAPER_RESULTS["after/mean_position_error_mm"],
)
#: benchmark variants beyond the named model configs: name -> overrides
EXTRA_VARIANTS = {"woa_rbf_val": ["model=woa_rbf", "model.fitness=validation"]}
KEYS = (
    "improvement/mean_pose_pct",
    "after/mean_position_error_mm",
    "before/mean_position_error_mm",
    "fit_seconds",
)
EXTRA = ("best_fitness_", "n_iter_", "stopped_reason_", "rank_", "condition_number_")


def variants() -> dict[str, list[str]]:
    """Every benchmarked variant and its config overrides."""
    return {name: [f"model={name}"] for name in conf_options("model")} | EXTRA_VARIANTS


def limit_threads() -> None:
    """One BLAS/torch thread per worker process when several workers share the cores."""
    import torch
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # applied for the life of the worker process
    torch.set_num_threads(1)


def run_case(cell: str, seed: int, names: list[str], quick: bool) -> list[dict[str, Any]]:
    """All variants on one (cell, seed) through the pipeline: records with metrics and fit time."""
    from ppps_bench.config import compose
    from ppps_bench.pipeline.experiment import run_config

    warnings.simplefilter("ignore")  # Eq. 20 leaves the travel (warn mode), GP bound notes
    table = variants()
    out = []
    for name in names:
        overrides = [*table[name], f"cell={cell}", f"seed={seed}", "tracking=off"]
        if quick:
            overrides.insert(0, "+experiment=smoke")
        result = run_config(compose(overrides))
        record = {"preset": cell, "seed": seed, "model": name}
        record.update(result.score.metrics)
        for attr in EXTRA:
            value = getattr(result.model, attr, None)
            if value is not None:
                record[attr.rstrip("_")] = value if isinstance(value, str) else float(value)
        out.append(record)
    return out


def summarize(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Median and quartiles of KEYS per (preset, model), in the order the records came."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["preset"], r["model"]), []).append(r)
    rows = []
    for (preset, model), rs in groups.items():
        row: dict[str, Any] = {"preset": preset, "model": model, "n_seeds": len(rs)}
        for key in KEYS:
            values = np.array([r[key] for r in rs], dtype=float)
            q25, q50, q75 = np.nanpercentile(values, [25, 50, 75])
            row[key] = {"median": q50, "q25": q25, "q75": q75}
        rows.append(row)
    return rows


def ranking(summary: list[dict[str, Any]], preset: str) -> list[str]:
    rows = [r for r in summary if r["preset"] == preset and r["model"] not in ("none", "oracle")]
    rows.sort(key=lambda r: -r["improvement/mean_pose_pct"]["median"])
    return [r["model"] for r in rows]


def fmt(stat: dict[str, float], digits: int) -> str:
    return f"{stat['median']:.{digits}f} [{stat['q25']:.{digits}f}, {stat['q75']:.{digits}f}]"


def markdown(summary: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    lines = [
        "# Compensation models: median [IQR] over seeds",
        "",
        f"Seeds {meta['seeds']}, presets {meta['presets']}, quick={meta['quick']}, "
        f"jobs={meta['jobs']}, wall {meta['wall_seconds']:.0f} s on {meta['machine']}.",
        f"Paper (WOA-RBF): mean pose improvement {PAPER_MEAN_POSE_PCT} %, mean position error "
        f"{PAPER_POSITION_MM[0]} -> {PAPER_POSITION_MM[1]} mm.",
        "",
    ]
    for preset in meta["presets"]:
        lines += [
            f"## preset `{preset}`",
            "",
            "| model | improvement/mean_pose_pct | after/mean_position_error_mm | fit_seconds |",
            "|---|---|---|---|",
        ]
        for r in (r for r in summary if r["preset"] == preset):
            lines.append(
                f"| {r['model']} | {fmt(r['improvement/mean_pose_pct'], 2)} | "
                f"{fmt(r['after/mean_position_error_mm'], 5)} | {fmt(r['fit_seconds'], 2)} |"
            )
        before = next(r for r in summary if r["preset"] == preset)
        lines += [
            "",
            f"before/mean_position_error_mm: {fmt(before['before/mean_position_error_mm'], 4)}",
            f"ranking by median improvement: {' > '.join(ranking(summary, preset))}",
            "",
        ]
    return "\n".join(lines)


def bar_plot(summary: list[dict[str, Any]], presets: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(dict.fromkeys(r["model"] for r in summary))
    width = 0.8 / len(presets)
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * len(models)), 4.5))
    x = np.arange(len(models))
    for i, preset in enumerate(presets):
        by = {r["model"]: r["improvement/mean_pose_pct"] for r in summary if r["preset"] == preset}
        med = np.array([by[m]["median"] if m in by else np.nan for m in models])
        lo = np.array([by[m]["q25"] if m in by else np.nan for m in models])
        hi = np.array([by[m]["q75"] if m in by else np.nan for m in models])
        ax.bar(
            x + (i - (len(presets) - 1) / 2) * width,
            med,
            width,
            yerr=[med - lo, hi - med],
            capsize=3,
            label=preset,
        )
    ax.axhline(PAPER_MEAN_POSE_PCT, color="k", ls="--", lw=1, label="paper WOA-RBF 85.07 %")
    ax.set_xticks(x, models, rotation=30, ha="right")
    ax.set_ylabel("improvement/mean_pose_pct (median, IQR)")
    ax.set_ylim(min(0.0, np.nanmin([r["improvement/mean_pose_pct"]["q25"] for r in summary])), 105)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def write_csv(records: list[dict[str, Any]], path: Path) -> None:
    import pandas as pd

    pd.DataFrame(records).to_csv(path, index=False)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 per preset")
    parser.add_argument("--cells", nargs="+", default=["paper", "tracker"])
    parser.add_argument("--models", nargs="+", default=list(variants()), choices=list(variants()))
    parser.add_argument("--quick", action="store_true", help="2 seeds, short searches (smoke)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--out", type=Path, default=Path("experiments/results/models"))
    parser.add_argument(
        "--replot", action="store_true", help="rewrite summary.md and the PNG from models.json"
    )
    args = parser.parse_args(argv)
    if args.replot:
        saved = json.loads((args.out / "models.json").read_text())
        (args.out / "summary.md").write_text(markdown(saved["summary"], saved["meta"]))
        bar_plot(saved["summary"], saved["meta"]["presets"], args.out / "improvement.png")
        return
    seeds = list(range(2 if args.quick else args.seeds))
    cases = [(p, s) for p in args.cells for s in seeds]
    args.out.mkdir(parents=True, exist_ok=True)

    from rich.progress import Progress

    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []
    with (
        Progress() as progress,
        ProcessPoolExecutor(
            args.jobs, initializer=limit_threads if args.jobs > 1 else None
        ) as pool,
    ):
        task = progress.add_task("preset x seed", total=len(cases))
        futures = [pool.submit(run_case, p, s, args.models, args.quick) for p, s in cases]
        for fut in as_completed(futures):
            records.extend(fut.result())
            progress.advance(task)
    wall = time.perf_counter() - t0
    order = {(p, s): i for i, (p, s) in enumerate(cases)}
    rank = {m: i for i, m in enumerate(args.models)}
    records.sort(key=lambda r: (order[r["preset"], r["seed"]], rank[r["model"]]))
    summary = summarize(records)
    meta = {
        "seeds": seeds,
        "presets": args.cells,
        "models": args.models,
        "quick": args.quick,
        "jobs": args.jobs,
        "wall_seconds": wall,
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "paper": {"improvement/mean_pose_pct": PAPER_MEAN_POSE_PCT},
    }
    result = {"meta": meta, "summary": summary, "records": records}
    (args.out / "models.json").write_text(json.dumps(result, indent=1, default=float))
    write_csv(records, args.out / "models.csv")
    (args.out / "summary.md").write_text(markdown(summary, meta))
    bar_plot(summary, args.cells, args.out / "improvement.png")
    print(markdown(summary, meta))


if __name__ == "__main__":
    main()
