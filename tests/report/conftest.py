"""One small tracking store made by the real CLI, shared by the report tests.

MLflow experiment ``benchmark`` holds two sweeps on the ``tracker`` cell (the smoke settings):
sweep A, 3 models x 2 seeds with one parent per cell; sweep B, one RBF run (so that the report
must be told which sweep to use). Experiment ``learning_curve`` holds one sweep of 2 models x 2
``n_train`` x 2 seeds. The paper report reads sweep A with ``--kind paper``.
"""

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest


def run_module(*args, cwd, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=os.environ.copy(),
    )


@dataclass(frozen=True)
class Store:
    root: Path
    uri: str
    sweep_a: str
    sweep_b: str
    parent_a: str
    parent_b: str
    sweep_lc: str


def _multirun(root, *overrides):
    proc = run_module(
        "ppps_bench", "-m", "+experiment=smoke", *overrides, f"paths.root_dir={root}", cwd=root
    )
    assert proc.returncode == 0, proc.stderr[-3000:]


def _parents(uri, experiment):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    runs = client.search_runs([exp.experiment_id], "tags.sweep = 'true'", order_by=["start_time"])
    return [(r.data.tags["sweep_id"], r.info.run_id) for r in runs]


@pytest.fixture(scope="session")
def store(tmp_path_factory) -> Store:
    root = tmp_path_factory.mktemp("report_store")
    _multirun(
        root, "name=benchmark", "model=woa_rbf,pso_rbf,linear", "seed=0,1",
        "tracking.parent_per=cell.name",
    )  # fmt: skip
    _multirun(root, "name=benchmark", "model=rbf", "seed=0")
    _multirun(
        root, "name=learning_curve", "model=linear,rbf", "dataset.n_train=40,80", "seed=0,1",
        "tracking.parent_per=cell.name",
    )  # fmt: skip
    uri = f"sqlite:///{root}/outputs/mlflow/mlflow.db"
    (a, parent_a), (b, parent_b) = _parents(uri, "benchmark")
    ((lc, _),) = _parents(uri, "learning_curve")
    return Store(root, uri, a, b, parent_a, parent_b, lc)


def pytest_collection_modifyitems(config, items):
    """Tests that need the CLI store (about 90 s to make) are ``slow``."""
    here = Path(__file__).parent
    for item in items:
        if "store" in getattr(item, "fixturenames", ()) and here in Path(item.path).parents:
            item.add_marker(pytest.mark.slow)
