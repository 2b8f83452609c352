"""Simulated cell -> measured-data file -> dataset=measured -> fit -> compensate -> the cell:
the same errors after compensation as the in-memory pipeline on the same data."""

import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pytest

from ppps_bench.axes import DRIVES
from ppps_bench.config import compose
from ppps_bench.measurements import Measurements, save_measurements
from ppps_bench.pipeline.experiment import run_config

#: a measured file declares no tracker, so both sides fit by ordinary least squares
SETTINGS = ["model=kinematic_calibration", "model.weighting=none", "tracking=off"]


@pytest.mark.slow
def test_measured_round_trip_matches_the_in_memory_pipeline(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        memory = run_config(
            compose(
                [f"paths.root_dir={tmp_path}", "cell=tracker", "dataset.box=workspace", *SETTINGS]
            )
        )
    ds = memory.dataset
    path = save_measurements(tmp_path / "campaign.csv", Measurements(ds.commanded, ds.measured))
    measured = run_config(
        compose(
            [f"paths.root_dir={tmp_path}", "dataset=measured", f"dataset.path={path}", *SETTINGS]
        )
    )
    np.testing.assert_array_equal(measured.dataset.X_train, ds.X_train)
    np.testing.assert_array_equal(measured.dataset.Y_train, ds.Y_train)
    model_file = tmp_path / "model.joblib"
    measured.model.save(model_file)
    targets = tmp_path / "targets.csv"
    pd.DataFrame(memory.trajectory, columns=["x", "y", "z", "alpha", "beta", "gamma"]).to_csv(
        targets, index=False, float_format="%.17g"
    )
    out = tmp_path / "drives.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "ppps_bench.compensate", "--model-uri", str(model_file),
         "--poses", str(targets), "--out", str(out), "--limits", "warn"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "not an MLflow run of the tracking store" in proc.stderr  # a model file: pickles
    commands = pd.read_csv(out)[list(DRIVES)].to_numpy()
    reached = memory.cell.fk_real(commands, limits="off")
    after = reached - memory.trajectory
    np.testing.assert_allclose(after, memory.score.after, atol=1e-9, rtol=0)
    assert np.abs(memory.score.after).max() > 1e-4  # a real residual, not a trivial zero
    q_expected = memory.cell.nominal.inverse_kinematics(memory.trajectory, limits="off")
    q_expected += memory.model.predict(memory.trajectory)
    np.testing.assert_allclose(commands, q_expected, atol=1e-8, rtol=0)


@pytest.mark.slow
def test_the_context_round_trips_through_the_file_the_fit_and_compensate(tmp_path):
    """A thermal campaign: its context columns through the file, a time split, a calibration
    with the thermal term, and ``compensate`` given the trajectory's context: the in-memory
    pipeline's commands and errors to 1e-9 mm."""
    from ppps_bench.axes import POSE_AXES
    from ppps_bench.context import model_input
    from ppps_bench.simulation.datasets import verification_context
    from ppps_bench.simulation.scoring import commanded_context

    fit = ["+model.terms=[thermal]", *SETTINGS]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        memory = run_config(
            compose([f"paths.root_dir={tmp_path}", "cell=thermal", "dataset=reachable_600",
                     "dataset.n=300", "dataset.n_train=250", *fit])
        )  # fmt: skip
    ds = memory.dataset
    assert "temperature_c" in ds.context
    path = save_measurements(
        tmp_path / "campaign.csv", Measurements(ds.commanded, ds.measured, context=ds.context)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        measured = run_config(
            compose([f"paths.root_dir={tmp_path}", "dataset=measured", f"dataset.path={path}",
                     "++dataset.split=time", "dataset.n_train=250", *fit])
        )  # fmt: skip
    np.testing.assert_array_equal(measured.dataset.X_train, ds.X_train)
    np.testing.assert_array_equal(measured.dataset.Y_train, ds.Y_train)
    for name, values in ds.context_train.items():
        np.testing.assert_array_equal(measured.dataset.context_train[name], values)
    model_file = measured.model.save(tmp_path / "model.joblib")
    context = verification_context(memory.cell, len(memory.trajectory), ds, 0)
    targets = pd.DataFrame(memory.trajectory, columns=list(POSE_AXES)).assign(**context)
    targets.to_csv(tmp_path / "targets.csv", index=False, float_format="%.17g")
    out = tmp_path / "drives.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "ppps_bench.compensate", "--model-uri", str(model_file),
         "--poses", str(tmp_path / "targets.csv"), "--out", str(out), "--limits", "warn"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    commands = pd.read_csv(out)[list(DRIVES)].to_numpy()
    expected = memory.cell.nominal.inverse_kinematics(memory.trajectory, limits="off")
    expected += memory.model.predict(model_input(memory.model, memory.trajectory, context))
    np.testing.assert_allclose(commands, expected, atol=1e-9, rtol=0)
    planned = commanded_context(memory.cell, commands, context)
    after = memory.cell.fk_real(commands, limits="off", context=planned) - memory.trajectory
    np.testing.assert_allclose(after, memory.score.after, atol=1e-9, rtol=0)
    assert np.abs(memory.score.after).max() > 1e-4  # a real residual, not a trivial zero
