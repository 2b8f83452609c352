"""A real PostgreSQL (pgserver's binary, a Unix socket, no apt step): a study shared by three
workers, one of them SIGKILLed and restarted; an MLflow server on PostgreSQL receiving the runs
of two workers; and no password anywhere on screen, on disk or on the server."""

import json
import signal
import time
import urllib.request
from pathlib import Path

import optuna
import pytest
from harness import mlflow_server, start
from optuna.trial import TrialState

pgserver = pytest.importorskip("pgserver", reason="the postgres extra is not installed")
pytestmark = pytest.mark.slow

SECRET = "S3cretPassw0rd"


@pytest.fixture(scope="module")
def postgres(tmp_path_factory):
    """A PostgreSQL server on a Unix socket with databases ``optuna`` and ``mlflow`` and a
    role ``bench`` whose password is :data:`SECRET`."""
    server = pgserver.get_server(tmp_path_factory.mktemp("pgdata"), cleanup_mode="stop")
    server.psql(f"CREATE ROLE bench LOGIN SUPERUSER PASSWORD '{SECRET}';")
    server.psql("CREATE DATABASE optuna OWNER bench;")
    server.psql("CREATE DATABASE mlflow OWNER bench;")
    socket_dir = server.get_uri().split("host=", 1)[1]
    yield lambda db: f"postgresql+psycopg://bench:{SECRET}@/{db}?host={socket_dir}"
    server.cleanup()


def no_secret_in(*texts):
    for text in texts:
        assert SECRET not in text


def no_secret_under(folder):
    for path in Path(folder).rglob("*"):
        if path.is_file() and path.suffix not in (".db", ".npz", ".png", ".joblib", ".pkl"):
            assert SECRET not in path.read_text(errors="ignore"), path


def test_three_workers_share_a_postgres_study_and_survive_a_kill(postgres, tmp_path):
    url = postgres("optuna")
    args = [
        "-m", "+experiment=smoke", "+hparams_search=woa_rbf_optuna", "hydra/sweeper/sampler=woa",
        "hydra.sweeper.sampler.population_size=3", f"hydra.sweeper.storage='{url}'",
        "hydra.sweeper.study_name=pg", "hydra.sweeper.n_trials=9",
        "hydra.sweeper.heartbeat_interval=1", "hydra.sweeper.grace_period=4",
        "model.max_iter=int(interval(5,40))", "model.population_size=int(interval(4,12))",
        "tracking=off",
    ]  # fmt: skip
    workers = [start(tmp_path, *args) for _ in range(3)]
    storage = optuna.storages.RDBStorage(url)
    try:
        for _ in range(900):  # kill the first worker while it runs a trial
            try:
                trials = optuna.load_study(study_name="pg", storage=storage).trials
            except KeyError:
                trials = []
            if sum(t.state == TrialState.COMPLETE for t in trials) >= 2 and any(
                t.state == TrialState.RUNNING for t in trials
            ):
                break
            time.sleep(0.1)
        else:
            pytest.fail("the study never got going")
        workers[0].send_signal(signal.SIGKILL)
        workers[0].wait(timeout=30)
        workers[0] = start(tmp_path, *args)  # restarted
        outputs = [w.communicate(timeout=600) for w in workers]
    finally:
        for w in workers:
            if w.poll() is None:
                w.kill()
    for w, (out, err) in zip(workers, outputs, strict=True):
        assert w.returncode == 0, err[-3000:]
        no_secret_in(out, err)
    trials = optuna.load_study(study_name="pg", storage=storage).trials
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len(complete) == 9
    assert not any(t.state == TrialState.RUNNING for t in trials)
    vectors = [tuple(sorted(t.params.items())) for t in complete]
    assert len(vectors) == len(set(vectors))
    no_secret_under(tmp_path)


def test_mlflow_server_on_postgres_receives_two_workers(postgres, tmp_path):
    with mlflow_server(postgres("mlflow"), tmp_path, tmp_path / "artifacts") as base:
        port = base.rsplit(":", 1)[1]
        uri = f"http://worker:{SECRET}@127.0.0.1:{port}"
        workers = [
            start(tmp_path / f"w{seed}", "+experiment=smoke", "model=linear", f"seed={seed}",
                  f"tracking.uri={uri}", "tracking.artifact_location=null")
            for seed in (0, 1)
            if (tmp_path / f"w{seed}").mkdir() is None
        ]  # fmt: skip
        for w in workers:
            out, err = w.communicate(timeout=600)
            assert w.returncode == 0, err[-3000:]
            no_secret_in(out, err)
            assert "worker:***@" in out
        body = json.dumps({"experiment_ids": [_experiment_id(base, "smoke")]}).encode()
        req = urllib.request.Request(
            f"{base}/api/2.0/mlflow/runs/search", data=body,
            headers={"Content-Type": "application/json"},
        )  # fmt: skip
        with urllib.request.urlopen(req, timeout=10) as r:
            runs = json.load(r)["runs"]
        assert sorted(r["data"]["tags"][0]["key"] != "" for r in runs) == [True, True]
        assert {r["info"]["status"] for r in runs} == {"FINISHED"}
        seeds = {t["value"] for r in runs for t in r["data"]["tags"] if t["key"] == "seed"}
        assert seeds == {"0", "1"}
        no_secret_in(json.dumps(runs))
        no_secret_under(tmp_path)  # local outputs and the server's artifact store


def _experiment_id(base, name):
    url = f"{base}/api/2.0/mlflow/experiments/get-by-name?experiment_name={name}"
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.load(r)["experiment"]["experiment_id"]
