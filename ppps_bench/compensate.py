"""``python -m ppps_bench.compensate``: compensated drive commands for target poses.

::

    python -m ppps_bench.compensate --model-uri runs:/<run_id>/model --poses targets.csv \\
        --out drives.csv [--limits strict|warn] [--tracking-uri URI]

``--model-uri`` is the MLflow model every run logs (``runs:/<id>/model``, ``models:/...``), a
local MLflow model folder, or a ppps-bench model file (``model.joblib``/``model.pkl`` of a run's
``artifacts/model/``): the model you compared is the model you deploy. ``--poses`` is a CSV with
``x,y,z,alpha,beta,gamma`` (mm, deg; an optional ``target_id``). The commands are

    q = IK_nom(P*) + Δd_hat(P*)   [dx1 dy1 dy2 dz1 dz2 dz3, mm from home]

with the nominal mechanism of the run (its logged config) or, for a local model, Table 1
(``--mechanism key=value`` overrides the ``mechanism`` config). Every row is flagged:
``guard_clipped`` (a guarded model clipped the correction), ``outside_box`` (the pose lies
outside the training box + margin), ``outside_travel`` (a command exceeds the drive travel) and
``outside_ball_hinge`` (a joint of the pose exceeds its travel or the ball-hinge range).
Strict by default: nothing is written when a command leaves the travel or the ball-hinge
range (exit 2, the lines named); ``--limits warn`` writes them with their flags, for dry runs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ppps_bench.axes import DRIVES, POSE_AXES
from ppps_bench.csv_io import FileFormatError, read_columns
from ppps_bench.kinematics import Mechanism


class CompensateError(RuntimeError):
    """What went wrong, in one line; exit code 2."""


def load_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Target poses (N, 6) [mm, deg] and their optional ``target_id``."""
    columns = read_columns(path, POSE_AXES, text=("target_id",))
    return np.column_stack([columns[a] for a in POSE_AXES]), columns.get("target_id")


def _is_mlflow_model_folder(path: Path) -> bool:
    return path.is_dir() and (path / "MLmodel").is_file()


def load_deployable(uri: str, tracking_uri: str | None) -> tuple[Any, str | None]:
    """``(model, run_id)``: the fitted ppps-bench model behind ``uri`` and its run, if any."""
    local = Path(uri)
    if local.is_file():
        from ppps_bench.pipeline.outputs import load_any

        return load_any(local), None
    import mlflow

    from ppps_bench.config import default_tracking_uri

    if not _is_mlflow_model_folder(local):
        mlflow.set_tracking_uri(tracking_uri or default_tracking_uri())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pyfunc = mlflow.pyfunc.load_model(uri)
    run_id = pyfunc.metadata.run_id
    return pyfunc.unwrap_python_model().model, run_id


def run_mechanism(run_id: str | None, overrides: Sequence[str]) -> Mechanism:
    """The nominal mechanism the model was fitted with (its run's config), else Table 1."""
    from omegaconf import OmegaConf

    from ppps_bench.config import build, compose_group

    if run_id is not None and not overrides:
        from mlflow.tracking import MlflowClient

        with tempfile.TemporaryDirectory() as tmp:
            try:
                path = MlflowClient().download_artifacts(run_id, "config.yaml", tmp)
                mechanism = OmegaConf.load(path).mechanism
                return build(mechanism, _convert_="all")
            except Exception:  # an older run without its config: the overrides decide
                pass
    return build(compose_group("mechanism", "paper_4ppps", overrides), _convert_="all")


def commands(model: Any, mechanism: Mechanism, poses: np.ndarray) -> pd.DataFrame:
    """The commands and their flags for ``poses`` (module doc)."""
    correction = np.asarray(model.predict(poses), dtype=float)
    if correction.shape != poses.shape or not np.isfinite(correction).all():
        raise CompensateError(f"the model returned drive errors of shape {correction.shape}")
    q = mechanism.nominal.inverse_kinematics(poses, limits="off") + correction
    travel = mechanism.limits.travel[mechanism.actuation.flat_index % 3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        within = mechanism.check_limits(poses, mode="warn")
    clipped = outside = np.zeros(len(poses), dtype=bool)
    if callable(getattr(model, "flags", None)):
        clipped, outside = model.flags(poses)
    frame = pd.DataFrame(poses, columns=list(POSE_AXES))
    for k, d in enumerate(DRIVES):
        frame[d] = q[:, k]
    for k, d in enumerate(DRIVES):
        frame[f"correction_{d}"] = correction[:, k]
    frame["guard_clipped"] = clipped
    frame["outside_box"] = outside
    frame["outside_travel"] = (np.abs(q) > travel).any(axis=1)
    frame["outside_ball_hinge"] = ~within
    return frame


def compensate(
    model_uri: str,
    poses_path: str | Path,
    out: str | Path,
    limits: str = "strict",
    tracking_uri: str | None = None,
    mechanism_overrides: Sequence[str] = (),
) -> pd.DataFrame:
    """Write the compensated commands for the poses of ``poses_path`` to ``out`` (module doc)."""
    try:
        poses, ids = load_poses(poses_path)
    except FileFormatError as exc:
        raise CompensateError(str(exc)) from None
    try:
        model, run_id = load_deployable(model_uri, tracking_uri)
    except Exception as exc:  # MLflow's and the loader's errors, in one line
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CompensateError(f"--model-uri {model_uri}: {message}") from None
    mechanism = run_mechanism(run_id, mechanism_overrides)
    frame = commands(model, mechanism, poses)
    if ids is not None:
        frame.insert(0, "target_id", ids)
    bad = frame["outside_travel"] | frame["outside_ball_hinge"]
    if limits == "strict" and bad.any():
        lines = ", ".join(str(i + 2) for i in np.flatnonzero(bad)[:20])
        raise CompensateError(
            f"{int(bad.sum())} target(s) would leave the drive travel or the ball-hinge range "
            f"(lines {lines}{' ...' if bad.sum() > 20 else ''} of {poses_path}); nothing written "
            "(--limits warn writes them, flagged)"
        )
    frame.to_csv(out, index=False, float_format="%.17g")  # exact: commands round-trip
    return frame


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ppps_bench.compensate",
        description="Compensated drive commands for target poses, from a logged model.",
    )
    parser.add_argument("--model-uri", required=True, help="runs:/<id>/model, a folder or a file")
    parser.add_argument("--poses", required=True, help="CSV of target poses x,y,z,alpha,beta,gamma")
    parser.add_argument("--out", required=True, help="CSV of drive commands to write")
    parser.add_argument("--limits", choices=("strict", "warn"), default="strict")
    parser.add_argument("--tracking-uri", default=None, help="MLflow store of runs:/ URIs")
    parser.add_argument(
        "--mechanism", nargs="*", default=[], help="overrides of the mechanism config, key=value"
    )
    args = parser.parse_args(argv)
    from ppps_bench.pipeline.tracking import configure_environment

    configure_environment()
    try:
        frame = compensate(
            args.model_uri, args.poses, args.out, args.limits, args.tracking_uri, args.mechanism
        )
    except CompensateError as exc:
        print(f"ppps-bench compensate: {exc}", file=sys.stderr)
        return 2
    flagged = {c: int(frame[c].sum()) for c in frame.columns if c.startswith(("guard", "outside"))}
    print(
        f"wrote {len(frame)} command(s) to {args.out}; flagged: "
        + ", ".join(f"{k} {v}" for k, v in flagged.items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
