"""``python -m ppps_bench +experiment=NAME [overrides]``: run, print, and track one experiment.

``-m`` runs a multirun (seed sweeps, ``+hparams_search=...`` Optuna sweeps); the task returns
``cfg.optimized_metric`` so sweepers can optimize it.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.table import Table

from ppps_bench import paper
from ppps_bench.axes import POSE_AXES
from ppps_bench.config import CONF_PATH, CONFIG_NAME, HYDRA_WHITELIST
from ppps_bench.pipeline.experiment import ConfigError, Result, build_components, convergence, run
from ppps_bench.pipeline.outputs import write_outputs
from ppps_bench.pipeline.tracking import RunTracker, flatten, git_info, parent_run_id
from ppps_bench.progress import reporting


def progress_context(console: Console, enabled: bool) -> AbstractContextManager[Any]:
    """A rich progress bar fed by :func:`ppps_bench.progress.report` (iteration, best fitness)."""
    if not enabled:
        return nullcontext()
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(
        TextColumn("fit"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("best fitness {task.fields[best]:.3e}"),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    )
    task = progress.add_task("fit", total=None, best=float("nan"))

    def update(iteration: int, total: int, best: float) -> None:
        if not progress.live.is_started:  # only models that iterate get a bar
            progress.start()
        progress.update(task, completed=iteration, total=total, best=best)

    @contextmanager
    def bar() -> Iterator[None]:
        try:
            with reporting(update):
                yield
        finally:
            progress.stop()

    return bar()


def print_result(console: Console, cfg: DictConfig, result: Result) -> None:
    m = result.score.metrics
    title = (
        f"{cfg.name}: model {type(result.model).__name__}, cell {result.cell.name}, "
        f"seed {cfg.seed}, fit {result.fit_seconds:.2f} s"
    )
    table = Table(title=title)
    table.add_column("axis")
    for col in ("mean before", "mean after", "impr. %", "paper %"):
        table.add_column(col, justify="right")
    for col in ("max before", "max after", "impr. %", "paper %"):
        table.add_column(col, justify="right", style="dim")
    for row in paper_beside(m):
        table.add_row(*row)
    console.print(table)
    console.print(
        f"mean pose accuracy improvement: {m['improvement/mean_pose_pct']:.2f} % "
        f"(paper {paper.PAPER_RESULTS['improvement/mean_pose_pct']} %)"
    )
    console.print(
        f"mean position error: {m['before/mean_position_error_mm']:.4f} -> "
        f"{m['after/mean_position_error_mm']:.4f} mm (paper "
        f"{paper.PAPER_RESULTS['before/mean_position_error_mm']} -> "
        f"{paper.PAPER_RESULTS['after/mean_position_error_mm']} mm)"
    )


def paper_beside(metrics: dict[str, float]) -> list[list[str]]:
    """Per axis: mean before, after, improvement, paper; max before, after, improvement, paper."""
    rows = []
    for a in POSE_AXES:
        unit = "mm" if a in "xyz" else "deg"
        row = [f"{a} [{unit}]"]
        for stat in ("mean", "max"):
            theirs = paper.PAPER_RESULTS.get(f"improvement/{stat}_{a}_pct")
            row += [
                f"{metrics[f'before/{stat}_abs_{a}']:.4g}",
                f"{metrics[f'after/{stat}_abs_{a}']:.3g}",
                f"{metrics[f'improvement/{stat}_{a}_pct']:.1f}",
                "—" if theirs is None else f"{theirs:.1f}",
            ]
        rows.append(row)
    return rows


def _one_line_warning(message: Any, category: Any, *args: Any, **kwargs: Any) -> None:
    print(f"warning ({category.__name__}): {message}", file=sys.stderr)


def run_tags(cfg: DictConfig, components: Any) -> dict[str, str]:
    tags = {
        "experiment": str(cfg.name),
        "model": type(components.model).__name__,
        "model_config": str(HydraConfig.get().runtime.choices.get("model", "")),
        "cell": components.cell_spec.name,
        "seed": str(cfg.seed),
        "trajectory": components.trajectory_spec.kind,
    }
    tags |= git_info()
    tags |= {str(k): str(v) for k, v in (cfg.get("tags") or {}).items()}
    return tags


def task(cfg: DictConfig) -> float:
    """The Hydra task: validate, run, print, track; returns ``cfg.optimized_metric``."""
    console = Console(width=None if sys.stdout.isatty() else 120)
    warnings.showwarning = _one_line_warning
    try:
        components = build_components(cfg)
    except ConfigError as exc:
        print(f"ppps-bench: config error: {exc}", file=sys.stderr)
        sys.exit(2)
    hc = HydraConfig.get()
    parent = parent_run_id(hc.sweep.dir) if hc.mode == RunMode.MULTIRUN else None
    run_name = f"{cfg.name}-{hc.runtime.choices.get('model', 'model')}-seed{cfg.seed}"
    tracking = OmegaConf.to_container(cfg.tracking, resolve=True)
    with RunTracker(tracking, run_name, run_tags(cfg, components), parent) as tracker:  # type: ignore[arg-type]
        resolved = OmegaConf.to_container(cfg, resolve=True)
        tracker.log_params(flatten(resolved))  # type: ignore[arg-type]
        result = run(cfg, components, progress_context(console, bool(cfg.get("progress", True))))
        print_result(console, cfg, result)
        art = write_outputs(result, cfg, Path(hc.runtime.output_dir))
        metrics = result.score.metrics
        tracker.log_metrics(metrics)
        curve = convergence(result.model)
        if curve is not None:
            tracker.log_series({"fit/best_fitness": curve})
        tracker.log_artifacts(art)
        if tracker.run_id:
            console.print(f"MLflow run {tracker.run_id} in {tracking['uri']}")  # type: ignore[index]
    metric = cfg.get("optimized_metric")
    if metric is None:
        return float("nan")
    if metric not in metrics:
        raise KeyError(f"optimized_metric {metric!r} is not a logged metric; see DESIGN.md §6")
    return float(metrics[metric])


main = hydra.main(
    config_path=CONF_PATH,
    config_name=CONFIG_NAME,
    execution_whitelist=list(HYDRA_WHITELIST),
)(task)
