"""Experiment CLI: config composition, the real CLI end to end, MLflow, multiruns, sweeps."""

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import optuna
import pytest
from omegaconf import OmegaConf

from ppps_bench.config import compose, conf_options
from ppps_bench.pipeline.experiment import ConfigError, build_components
from ppps_bench.simulation import preset

EXPERIMENTS = conf_options("experiment")


def compose_cfg(*overrides, tmp_path):
    return compose([f"paths.root_dir={tmp_path}", *overrides])


def cli(*args, root, timeout=300, env=None):
    """Run the real CLI in a subprocess with every output under ``root``."""
    cmd = [sys.executable, "-m", "ppps_bench", *args, f"paths.root_dir={root}"]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=timeout, cwd=root, env=env or os.environ.copy()
    )


def mlflow_client(root):
    from mlflow.tracking import MlflowClient

    return MlflowClient(f"sqlite:///{root}/outputs/mlflow/mlflow.db")


def runs(root):
    client = mlflow_client(root)
    exp = client.get_experiment_by_name("ppps-bench")
    return client, client.search_runs([exp.experiment_id], order_by=["start_time ASC"])


# ---------------------------------------------------------------- composition (no subprocess)
@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_composes_and_builds_its_config(experiment, tmp_path):
    """Every model parameter the config states (``${default:}`` resolved) reaches the model."""
    cfg = compose_cfg(f"+experiment={experiment}", tmp_path=tmp_path)
    components = build_components(cfg)
    stated = OmegaConf.to_container(cfg.model, resolve=True)
    target = stated.pop("_target_")
    assert f"{type(components.model).__module__}.{type(components.model).__name__}".endswith(
        target.rsplit(".", 1)[-1]
    )
    params = components.model.get_params(deep=False)
    for key, value in stated.items():
        if key != "mechanism":
            assert params[key] == value, key
    assert cfg.name == experiment


def test_expected_experiments_exist():
    required = {"rbf", "pso_rbf", "woa_rbf", "paper_comparison", "smoke"}
    assert required <= set(EXPERIMENTS)


def test_presets_inherit_as_declared():
    """tracker = paper + a tracker; compliant = tracker + the column sink (conf/cell/)."""
    paper, tracker, compliant = preset("paper"), preset("tracker"), preset("compliant")
    assert paper.tracker is None and paper.compliance is None
    assert tracker.errors == paper.errors and tracker.tracker is not None
    assert compliant.errors == paper.errors and compliant.tracker == tracker.tracker
    assert compliant.compliance.compliance_mm_per_kN == pytest.approx(4.29e-4)
    assert preset("none").errors.sample(np.random.default_rng(0)).is_zero


@pytest.mark.parametrize("name", ["paper", "none", "tracker", "compliant"])
def test_cli_cell_choice_builds_the_preset(name, tmp_path):
    spec = build_components(compose_cfg(f"cell={name}", tmp_path=tmp_path)).cell_spec
    assert spec == preset(name)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("model.population_size=-5", "model.population_size"),
        ("dataset.n_train=700", "dataset.n_train"),
        ("seed=-1", "seed"),
        ("trajectory.kind=spiral", "trajectory.kind"),
    ],
)
def test_bad_config_values_name_the_key(override, key, tmp_path):
    cfg = compose_cfg("+experiment=smoke", override, tmp_path=tmp_path)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        build_components(cfg)


# ---------------------------------------------------------------- the real CLI
@pytest.fixture(scope="module")
def smoke_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("smoke")
    t0 = time.perf_counter()
    proc = cli("+experiment=smoke", root=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert time.perf_counter() - t0 < 60
    return root, proc


def test_smoke_run_end_to_end(smoke_root):
    root, proc = smoke_root
    assert "mean pose accuracy improvement" in proc.stdout and "paper 85.07" in proc.stdout
    client, found = runs(root)
    assert len(found) == 1
    run = found[0]
    assert run.info.status == "FINISHED"
    metrics = run.data.metrics
    for key in (
        "before/mean_abs_x",
        "after/max_abs_gamma",
        "improvement/mean_pose_pct",
        "before/mean_position_error_mm",
        "after/mean_position_error_mm",
        "prediction/eps_mean_dz3",
        "fit_seconds",
    ):
        assert key in metrics, key
    assert metrics["after/mean_position_error_mm"] < metrics["before/mean_position_error_mm"]
    tags = run.data.tags
    assert tags["experiment"] == "smoke" and tags["cell"] == "tracker" and tags["seed"] == "0"
    assert tags["model"] == "WOARBF" and len(tags["git_commit"]) == 40
    assert run.data.params["model.population_size"] == "10"
    history = client.get_metric_history(run.info.run_id, "fit/best_fitness")
    assert len(history) == 15 and [m.step for m in history] == list(range(15))
    names = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"config.yaml", "metrics.json", "trajectory_errors.csv", "test_predictions.csv"} <= names
    assert {"figures", "model", "convergence.csv"} <= names
    figures = {a.path for a in client.list_artifacts(run.info.run_id, "figures")}
    assert {"figures/pose_errors.png", "figures/convergence.png"} <= figures


def test_bad_config_exits_before_computing(tmp_path):
    proc = cli("+experiment=smoke", "model.population_size=-5", "tracking=off", root=tmp_path)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if "config error" in line]
    assert len(lines) == 1 and "model.population_size" in lines[0]
    assert not (tmp_path / "data").exists()  # no dataset was built


def test_unknown_model_is_rejected(tmp_path):
    proc = cli("+experiment=smoke", "model=bogus", "tracking=off", root=tmp_path)
    assert proc.returncode != 0
    assert "model/bogus" in proc.stderr


def test_failed_run_is_closed_failed_with_traceback(tmp_path):
    # more RBF centres than training samples: only the fit can tell, so the run has started
    proc = cli("+experiment=smoke", "model.n_centers=500", root=tmp_path)
    assert proc.returncode != 0
    client, found = runs(tmp_path)
    assert [r.info.status for r in found] == ["FAILED"]
    local = Path(client.download_artifacts(found[0].info.run_id, "traceback.txt", str(tmp_path)))
    assert "n_centers" in local.read_text()


def test_missing_trajectory_csv_is_a_config_error(tmp_path):
    proc = cli(
        "+experiment=smoke",
        "trajectory.kind=csv",
        f"trajectory.path={tmp_path / 'missing.csv'}",
        "tracking=off",
        root=tmp_path,
    )
    assert proc.returncode == 2 and "trajectory.path" in proc.stderr


def test_multirun_with_joblib_launcher_nests_runs(tmp_path):
    proc = cli(
        "-m", "+experiment=smoke", "seed=0,1", "hydra/launcher=local_parallel", root=tmp_path
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    _, found = runs(tmp_path)
    parents = [r for r in found if r.data.tags.get("sweep") == "true"]
    children = [r for r in found if "mlflow.parentRunId" in r.data.tags]
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    assert len(children) == 2
    assert {r.data.tags["mlflow.parentRunId"] for r in children} == {parents[0].info.run_id}
    assert {r.data.tags["seed"] for r in children} == {"0", "1"}


def test_optuna_sweep_with_woa_sampler(tmp_path):
    proc = cli(
        "-m",
        "+experiment=smoke",
        "+hparams_search=woa_rbf_optuna",
        "hydra/sweeper/sampler=woa",
        "hydra.sweeper.n_trials=4",
        "hydra.sweeper.sampler.population_size=2",
        "tracking=off",
        root=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    study = optuna.load_study(
        study_name="smoke", storage=f"sqlite:///{tmp_path}/outputs/optuna/smoke.db"
    )
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 4
    assert all(5 <= t.params["model.n_centers"] <= 40 for t in complete)


def test_two_worker_processes_share_one_study(tmp_path):
    args = [
        "-m",
        "+experiment=smoke",
        "+hparams_search=woa_rbf_optuna",
        "hydra.sweeper.n_trials=2",
        "tracking=off",
        f"paths.root_dir={tmp_path}",
    ]
    cmd = [sys.executable, "-m", "ppps_bench", *args]
    workers = [
        subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path
        )
        for _ in range(2)
    ]
    for w in workers:
        _, err = w.communicate(timeout=300)
        assert w.returncode == 0, err[-3000:]
    study = optuna.load_study(
        study_name="smoke", storage=f"sqlite:///{tmp_path}/outputs/optuna/smoke.db"
    )
    assert sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials) == 4


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_mlflow_server_lists_smoke_runs_over_rest(smoke_root, tmp_path):
    root, _ = smoke_root
    port = _free_port()
    server = subprocess.Popen(
        [
            sys.executable, "-m", "mlflow", "server",
            "--backend-store-uri", f"sqlite:///{root}/outputs/mlflow/mlflow.db",
            "--host", "127.0.0.1", "--port", str(port), "--workers", "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                with urllib.request.urlopen(f"{base}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                time.sleep(0.5)
        else:
            pytest.fail("mlflow server did not come up on 127.0.0.1")
        with urllib.request.urlopen(
            f"{base}/api/2.0/mlflow/experiments/get-by-name?experiment_name=ppps-bench", timeout=10
        ) as r:
            exp_id = json.load(r)["experiment"]["experiment_id"]
        body = json.dumps({"experiment_ids": [exp_id], "max_results": 10}).encode()
        req = urllib.request.Request(
            f"{base}/api/2.0/mlflow/runs/search",
            data=body,
            headers={"Content-Type": "application/json"},
        )
        with urllib.request.urlopen(req, timeout=10) as r:
            listed = json.load(r)["runs"]
        assert len(listed) == 1
        metrics = {m["key"] for m in listed[0]["data"]["metrics"]}
        assert "improvement/mean_pose_pct" in metrics
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()


def test_ctrl_c_closes_the_run_killed(tmp_path):
    """SIGINT during the fit ends the MLflow run KILLED, never FINISHED."""
    import signal

    cmd = [
        sys.executable, "-m", "ppps_bench", "+experiment=smoke", "model.max_iter=1000000",
        "model.tol=null", f"paths.root_dir={tmp_path}",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    db = tmp_path / "outputs" / "mlflow" / "mlflow.db"
    try:
        for _ in range(240):  # wait until the run exists and the fit has started
            if db.exists() and (tmp_path / "data" / "cache").exists():
                _, found = runs(tmp_path)
                if found and found[0].info.status == "RUNNING":
                    break
            time.sleep(0.5)
        else:
            pytest.fail("the run never started")
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    _, found = runs(tmp_path)
    assert [r.info.status for r in found] == ["KILLED"]
