"""One experiment: build the cell, measure a dataset, fit, compensate, score, track.

Everything is built from the composed Hydra config before any computation, so a bad value
fails in a second with a message naming its key (:class:`ConfigError`).
"""

from __future__ import annotations

import json
import time
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from hydra.errors import InstantiationException
from omegaconf import DictConfig, OmegaConf

from ppps_bench import paper
from ppps_bench.cell import Cell, CellSpec
from ppps_bench.config import build
from ppps_bench.datasets import Dataset, DatasetSpec, build_dataset
from ppps_bench.mechanism import Mechanism
from ppps_bench.models import Oracle
from ppps_bench.scoring import DRIVES, Score, evaluate_compensation
from ppps_bench.trajectories import TrajectorySpec
from ppps_bench.validation import POSE_AXES

#: model hyper-parameters that must be positive integers when a model has them
POSITIVE_INT_PARAMS = ("population_size", "max_iter", "n_centers", "n_init", "max_epochs")


class ConfigError(ValueError):
    """A config value is invalid; the message names the key."""


@dataclass
class Components:
    mechanism: Mechanism
    cell_spec: CellSpec
    dataset_spec: DatasetSpec
    trajectory_spec: TrajectorySpec
    model: Any


@dataclass
class Result:
    cell: Cell
    dataset: Dataset
    trajectory: np.ndarray
    model: Any
    score: Score
    fit_seconds: float


def _build(cfg: DictConfig, key: str) -> Any:
    try:
        return build(cfg[key])
    except InstantiationException as exc:
        cause = exc.__cause__ or exc
        raise ConfigError(f"{key}: {cause}") from exc
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{key}: {exc}") from exc


def build_components(cfg: DictConfig) -> Components:
    """Instantiate and validate every component; raises :class:`ConfigError` naming the key."""
    seed = cfg.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    parts = {key: _build(cfg, key) for key in ("mechanism", "errors", "dataset", "trajectory")}
    expected = {
        "mechanism": Mechanism,
        "errors": CellSpec,
        "dataset": DatasetSpec,
        "trajectory": TrajectorySpec,
    }
    for key, cls in expected.items():
        if not isinstance(parts[key], cls):
            raise ConfigError(f"{key}._target_ must build a {cls.__name__}, got {parts[key]!r}")
    model = _build(cfg, "model")
    if not (hasattr(model, "fit") and hasattr(model, "predict")):
        raise ConfigError(f"model._target_ must build an estimator with fit/predict, got {model!r}")
    params = model.get_params() if hasattr(model, "get_params") else {}
    for name in POSITIVE_INT_PARAMS:
        value = params.get(name)
        if value is not None and (
            not isinstance(value, int) or isinstance(value, bool) or value < 1
        ):
            raise ConfigError(f"model.{name} must be a positive integer, got {value!r}")
    metric = cfg.get("optimized_metric")
    if metric is not None and not isinstance(metric, str):
        raise ConfigError(f"optimized_metric must be a metric name, got {metric!r}")
    return Components(
        parts["mechanism"], parts["errors"], parts["dataset"], parts["trajectory"], model
    )


def run(cfg: DictConfig, components: Components, reporter: Any = None) -> Result:
    """Simulate, measure, fit (with ``reporter`` as the progress context), compensate, score."""
    seed = int(cfg.seed)
    mech = components.mechanism
    cell = components.cell_spec.build(seed, mech)
    traj_spec = components.trajectory_spec
    trajectory = traj_spec.poses(mech)
    cache = cfg.paths.get("cache_dir")
    dataset = build_dataset(cell, components.dataset_spec, seed, trajectory, cache)
    model = components.model
    if isinstance(model, Oracle):
        model.set_params(cell=cell)
    t0 = time.perf_counter()
    with reporter if reporter is not None else nullcontext():
        model.fit(dataset.X_train, dataset.Y_train)
    fit_seconds = time.perf_counter() - t0
    score = evaluate_compensation(cell, model, trajectory, dataset, limits=traj_spec.limits)
    score.metrics["fit_seconds"] = fit_seconds
    return Result(cell, dataset, trajectory, model, score, fit_seconds)


def convergence(model: Any) -> list[float] | None:
    """Best fitness per iteration of a metaheuristic model, if it kept one."""
    curve = getattr(model, "convergence_", None)
    return None if curve is None else [float(v) for v in np.asarray(curve).ravel()]


def write_outputs(result: Result, cfg: DictConfig, out: Path) -> Path:
    """Write config, metrics, per-pose CSVs, the fitted model and figures under ``out/``."""
    out.mkdir(parents=True, exist_ok=True)
    art = out / "artifacts"
    art.mkdir(exist_ok=True)
    (art / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    (art / "metrics.json").write_text(json.dumps(result.score.metrics, indent=2, sort_keys=True))
    s = result.score
    cols = [f"target_{a}" for a in POSE_AXES]
    frame = pd.DataFrame(s.targets, columns=cols)
    for k, d in enumerate(DRIVES):
        frame[f"correction_{d}"] = s.predicted[:, k]
    for k, a in enumerate(POSE_AXES):
        frame[f"before_{a}"] = s.before[:, k]
        frame[f"after_{a}"] = s.after[:, k]
    frame.to_csv(art / "trajectory_errors.csv", index_label="pose")
    ds = result.dataset
    test = pd.DataFrame(ds.X_test, columns=list(POSE_AXES))
    for k, d in enumerate(DRIVES):
        test[f"true_{d}"] = ds.Y_test[:, k]
        test[f"exact_{d}"] = s.test_exact[:, k]
        test[f"pred_{d}"] = s.test_predicted[:, k]
    test.to_csv(art / "test_predictions.csv", index_label="sample")
    curve = convergence(result.model)
    if curve is not None:
        pd.DataFrame({"best_fitness": curve}).to_csv(art / "convergence.csv", index_label="iter")
    if hasattr(result.model, "save"):
        (art / "model").mkdir(exist_ok=True)
        result.model.save(art / "model" / "model.joblib")
    from ppps_bench.figures import convergence_figure, trajectory_error_figure

    figs = art / "figures"
    figs.mkdir(exist_ok=True)
    trajectory_error_figure(
        s.before, s.after, type(result.model).__name__, figs / "pose_errors.png"
    )
    if curve is not None:
        convergence_figure(curve, type(result.model).__name__, figs / "convergence.png")
    return art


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
