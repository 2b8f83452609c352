"""What a run writes under its output folder: config, metrics, per-pose CSVs, model, figures."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from ppps_bench.axes import DRIVES, POSE_AXES
from ppps_bench.pipeline.experiment import Result, convergence
from ppps_bench.report.figures import convergence_figure, trajectory_error_figure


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
    figs = art / "figures"
    figs.mkdir(exist_ok=True)
    trajectory_error_figure(
        s.before, s.after, type(result.model).__name__, figs / "pose_errors.png"
    )
    if curve is not None:
        convergence_figure(curve, type(result.model).__name__, figs / "convergence.png")
    return art
