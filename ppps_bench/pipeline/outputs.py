"""What a run writes under its output folder: config, metrics, per-pose CSVs, model, figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from ppps_bench.axes import DRIVES, POSE_AXES
from ppps_bench.pipeline.experiment import Result, convergence
from ppps_bench.pipeline.secrets import redact
from ppps_bench.report.figures import convergence_figure, drift_figure, trajectory_error_figure

MODEL_FILE = "model.joblib"
PICKLE_FILE = "model.pkl"


def save_any(model: Any, folder: Path) -> Path:
    """Save ``model`` into ``folder``: its own ``save`` if it has one, else a pickle."""
    folder.mkdir(parents=True, exist_ok=True)
    if callable(getattr(model, "save", None)):
        path = folder / MODEL_FILE
        model.save(path)
        return path
    import joblib

    path = folder / PICKLE_FILE
    joblib.dump(model, path)
    return path


def load_any(path: str | Path) -> Any:
    """The model :func:`save_any` wrote (ppps-bench's loader checks the file's contents)."""
    path = Path(path)
    if path.name == PICKLE_FILE:
        import joblib

        return joblib.load(path)
    from ppps_bench.models import load_model

    return load_model(path)


def write_outputs(result: Result, cfg: DictConfig, out: Path) -> Path:
    """Write config, metrics, per-pose CSVs, the fitted model and figures under ``out/``."""
    out.mkdir(parents=True, exist_ok=True)
    art = out / "artifacts"
    art.mkdir(exist_ok=True)
    (art / "config.yaml").write_text(redact(OmegaConf.to_yaml(cfg, resolve=True)))
    (art / "metrics.json").write_text(json.dumps(result.score.metrics, indent=2, sort_keys=True))
    s = result.score
    frame = pd.DataFrame(s.targets, columns=[f"target_{a}" for a in POSE_AXES])
    for k, d in enumerate(DRIVES):
        frame[f"correction_{d}"] = s.predicted[:, k]
    if s.before is not None and s.after is not None:
        for k, a in enumerate(POSE_AXES):
            frame[f"before_{a}"] = s.before[:, k]
            frame[f"after_{a}"] = s.after[:, k]
    frame.to_csv(art / "trajectory_errors.csv", index_label="pose")
    ds = result.dataset
    test = pd.DataFrame(ds.X_test, columns=list(POSE_AXES))
    for k, d in enumerate(DRIVES):
        test[f"true_{d}"] = ds.Y_test[:, k]
        if s.test_exact is not None:
            test[f"exact_{d}"] = s.test_exact[:, k]
        test[f"pred_{d}"] = s.test_predicted[:, k]
    test.to_csv(art / "test_predictions.csv", index_label="sample")
    curve = convergence(result.model)
    if curve is not None:
        pd.DataFrame({"best_fitness": curve}).to_csv(art / "convergence.csv", index_label="iter")
    save_any(result.model, art / "model")
    figs = art / "figures"
    figs.mkdir(exist_ok=True)
    label = type(getattr(result.model, "model_", result.model)).__name__
    if s.before is not None and s.after is not None:
        trajectory_error_figure(s.before, s.after, label, figs / "pose_errors.png")
    if curve is not None:
        convergence_figure(curve, label, figs / "convergence.png")
    write_drift(result, art, figs)
    return art


def write_drift(result: Result, art: Path, figs: Path) -> None:
    """For a measured dataset with ``timestamp`` or ``temperature_c``: the cross-validated
    residual per training pose (``cv_residuals.csv``) and its plot against them."""
    meta = result.dataset.meta
    residual = meta.get("cv_residual")
    axes = {
        label: np.asarray(meta[key], dtype=float)[result.dataset.train_idx]
        for key, label in (("timestamp", "time [s]"), ("temperature_c", "temperature [°C]"))
        if meta.get(key) is not None
    }
    if residual is None:
        return
    frame = pd.DataFrame(residual, columns=[f"cv_residual_{d}" for d in DRIVES])
    for label, values in axes.items():
        frame[label] = values
    frame.to_csv(art / "cv_residuals.csv", index_label="train_sample")
    if axes:
        drift_figure(residual, axes, figs / "drift.png")
