"""Values that overflow, exhaust memory or were taken silently: refused before any work, in one
line that names the full override path and the allowed values."""

import os
import subprocess
import time

import numpy as np
import pytest

from ppps_bench.checks import machine_memory_bytes, memory_budget_bytes
from ppps_bench.config import compose
from ppps_bench.kinematics import Mechanism
from ppps_bench.measurements import Measurements, save_measurements
from ppps_bench.pipeline.command_line import check_command_line
from ppps_bench.pipeline.experiment import ConfigError, build_components
from ppps_bench.pipeline.preflight import check_database_url, check_tracking
from ppps_bench.simulation.datasets import remove_orphans
from tests.harness import cli_command

POSE_HEADER = "x,y,z,alpha,beta,gamma\n"


def refusal(root, *overrides, base=("+experiment=smoke",)):
    cfg = compose([f"paths.root_dir={root}", *base, "tracking=off", *overrides])
    with pytest.raises(ConfigError) as info:
        build_components(cfg)
    message = str(info.value)
    assert "\n" not in message and message.startswith(info.value.key)
    assert not (root / "data").exists()  # nothing was simulated
    return info.value.key, message


@pytest.mark.parametrize(
    ("overrides", "key", "allowed"),
    [
        # numbers past what float64, torch or a physical cell can take
        (["seed=18446744073709551616", "model=mlp"], "seed", "[0, 9223372036854775807]"),
        (["dataset.margin=1e300"], "dataset.margin", "[0.0, 10.0]"),
        (["dataset.box=[[0,0,0,0,0,0],[1e308,1,1,1,1,1]]"], "dataset.box", "±100000 mm"),
        (["cell.errors.scale=1e6"], "cell.errors.scale", "[0.0, 1000.0]"),
        (["cell.errors.scale=1e308"], "cell.errors.scale", "[0.0, 1000.0]"),
        (["cell.errors.scale=1000", "cell.errors.blocks.dM.scale=10"], "cell.errors.scale", "1000"),
        (["cell.errors.blocks.dS.scale=1e308"], "cell.errors.blocks.dS.scale", "1000.0]"),
        (["cell.tracker.mpe_um=1e300"], "cell.tracker.mpe_um", "[0.0, 100000.0]"),
        (["cell.tracker.mpe_um_per_m=1e300"], "cell.tracker.mpe_um_per_m", "[0.0, 100000.0]"),
        (["cell=compliant", "cell.compliance.mass_t=1e6"], "cell.compliance.compliance_mm_per_kN",
         "<= 1000 mm"),
        (["model=mlp", "model.learning_rate=1e300"], "model.learning_rate", "(0.0, 10.0]"),
        (["model=mlp", "model.weight_decay=1e300"], "model.weight_decay", "[0.0, 1000.0]"),
        # sizes past the machine's memory, named with the largest allowed value
        (["dataset.n=1000000000"], "dataset.n", "dataset.n <= "),
        (["trajectory.n=1000000000"], "trajectory.n", "trajectory.n <= "),
        (["model.population_size=100000000"], "model.population_size",
         "model.population_size <= "),
        (["model=rbf", "model.n_centers=90", "model.centers=greedy", "dataset.n=2000000",
          "dataset.n_train=1999990"], "dataset.n_train", "allowed: dataset.n_train <= "),
        (["model=gp", "dataset.n=400000", "dataset.n_train=300000"], "dataset.n_train",
         "GPCompensator.fit on dataset.n_train=300000 poses"),
        (["model=mlp", "model.hidden_layers=[100000,100000,100000]"], "model.hidden_layers",
         "a smaller model.hidden_layers"),
        # values taken silently
        (["model=mlp", "model.hidden_layers=[]"], "model.hidden_layers", "non-empty list"),
        (["progress=maybe"], "progress", "true or false"),
        (["name=''"], "name", "non-empty"),
        (["name=a/b"], "name", "one folder name"),
        (["tracking=mlflow", "tracking.parent_per=bogus.key"], "tracking.parent_per",
         "path of a value"),
        (["tracking=mlflow", "tracking.parent_per=cell.nme"], "tracking.parent_per",
         "did you mean cell.name?"),
        (["tracking=mlflow", "tracking.parent_per=cell"], "tracking.parent_per", "path of a value"),
        (["model=linear", "dataset.n=12", "dataset.n_train=10", "validation.folds=2"],
         "validation.folds", "allowed: validation.folds in [4, 10]"),
    ],
)  # fmt: skip
def test_each_value_is_refused_before_work(overrides, key, allowed, tmp_path):
    got_key, message = refusal(tmp_path, *overrides)
    assert got_key == key and allowed in message, message


def test_a_memory_refusal_says_its_estimate(tmp_path):
    _, message = refusal(tmp_path, "model.population_size=100000000")
    assert "GiB" in message and "WOARBF.fit on dataset.n_train=100 poses" in message
    assert memory_budget_bytes() == int(0.5 * machine_memory_bytes())


def test_the_allowed_size_is_accepted(tmp_path):
    _, message = refusal(tmp_path, "model.population_size=100000000")
    largest = int(message.rsplit("<= ", 1)[1].split()[0])
    cfg = compose([f"paths.root_dir={tmp_path}", "+experiment=smoke", "tracking=off",
                   f"model.population_size={largest}"])  # fmt: skip
    build_components(cfg)
    cfg.model.population_size = largest + 1
    with pytest.raises(ConfigError, match=r"model\.population_size"):
        build_components(cfg)


def write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("rows", "expected"),
    [
        ("0,0,1055,0,0,0\n", "1 pose; a trajectory needs at least 2"),
        ("0,0,1.055,0,0,0\n0.01,0,1.06,0,0,0\n", "look like metres"),
        ("0,0,1055,0,0,0\n1e308,0,1055,0,0,0\n", "line 3: the pose"),
    ],
)
def test_a_trajectory_file_out_of_range_is_refused(rows, expected, tmp_path):
    path = write(tmp_path / "traj.csv", POSE_HEADER + rows)
    key, message = refusal(tmp_path, "trajectory.kind=csv", f"trajectory.path={path}")
    assert key == "trajectory.path" and expected in message, message


def test_a_measured_file_too_small_for_five_folds(tmp_path):
    mech = Mechanism.paper()
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-20, 20, (8, 2)), 1055 + rng.uniform(0, 20, 8),
                             rng.uniform(-0.2, 0.2, (8, 3))])  # fmt: skip
    path = save_measurements(
        tmp_path / "m.csv", Measurements(mech.inverse_kinematics(poses), poses)
    )
    key, message = refusal(
        tmp_path, "dataset=measured", f"dataset.path={path}", "model=linear", base=()
    )
    assert key == "validation.folds" and "validation.folds=5 on dataset.n_train=7" in message
    assert "dataset.n_train >= 8" in message  # no fold count leaves 7 rows of 7


@pytest.mark.parametrize(
    ("uri", "expected"),
    [
        ("http://127.0.0.1:99999", "port in 1-65535"),
        ("http://[::1", "is not a valid URI (Invalid IPv6 URL)"),
        ('"sqlite:///x.db"', "must start with one of"),
    ],
)
def test_bad_tracking_uris_are_one_line(uri, expected):
    with pytest.raises(ConfigError) as info:
        check_tracking({"enabled": True, "uri": uri})
    assert info.value.key == "tracking.uri" and expected in str(info.value)


def test_a_file_store_is_refused_as_mlflow_refuses_it(tmp_path, monkeypatch):
    tracking = {"enabled": True, "uri": f"file://{tmp_path}/mlruns"}
    monkeypatch.delenv("MLFLOW_ALLOW_FILE_STORE", raising=False)
    with pytest.raises(ConfigError, match="MLFLOW_ALLOW_FILE_STORE=true"):
        check_tracking(tracking)
    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")  # MLflow's own opt-out
    check_tracking(tracking)


def test_a_database_port_out_of_range():
    with pytest.raises(ConfigError, match="not in 1-65535"):
        check_database_url("hydra.sweeper.storage", "postgresql://u@127.0.0.1:99999/db")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["model=rbf", "model=mlp"], "model is given twice on the command line (model=rbf and"),
        (["seed=1", "+experiment=smoke", "seed=2"], "seed is given twice"),
        (["-m", "model=rbf,mlp", "model=gp"], "model is given twice"),
    ],
)
def test_the_same_key_twice_is_refused(args, expected):
    refusal_line = check_command_line(args)
    assert refusal_line is not None and refusal_line.startswith(expected)


def test_orphan_cache_files_are_removed_but_a_live_writer_is_kept(tmp_path):
    key = "ab" * 32
    dead = subprocess.Popen(["true"])
    dead.wait()
    orphan = write(tmp_path / f".{key}.npz.{dead.pid}.x1y2z3.tmp", "partial")
    live = write(tmp_path / f".{key}.npz.{os.getpid()}.a1b2c3.tmp", "being written")
    old = write(tmp_path / f".{key}.json.a1b2c3.tmp", "no pid, old")
    os.utime(old, (time.time() - 120, time.time() - 120))
    entry = write(tmp_path / f"{key}.npz", "an entry")
    assert sorted(remove_orphans(tmp_path)) == sorted([orphan, old])
    assert live.exists() and entry.exists()


def test_the_cli_refuses_in_one_line_with_exit_code_2(tmp_path):
    proc = subprocess.run(
        cli_command(tmp_path, "+experiment=smoke", "tracking=off", "dataset.n=1000000000"),
        capture_output=True, text=True, cwd=tmp_path, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ppps-bench: config error: dataset.n=")
    assert not (tmp_path / "data").exists()


def test_a_measured_value_out_of_range_names_its_line_and_column(tmp_path):
    from ppps_bench.csv_io import FileFormatError
    from ppps_bench.measurements import load_measurements

    header = "dx1,dy1,dy2,dz1,dz2,dz3,x,y,z,alpha,beta,gamma\n"
    path = write(
        tmp_path / "m.csv", header + "0,0,0,0,0,0,0,0,1055,0,0,0\n0,0,0,0,0,0,0,0,1e308,0,0,0\n"
    )
    with pytest.raises(FileFormatError, match=r"line 3, column z: 1e\+308 is out of range"):
        load_measurements(path, Mechanism.paper())


def test_a_cache_write_names_its_temporary_file_by_its_pid(tmp_path):
    from ppps_bench.files import atomic_write

    seen = []
    atomic_write(tmp_path / "k.npz", lambda tmp: seen.append(tmp.name) or tmp.write_text("x"))
    assert seen[0].startswith(f".k.npz.{os.getpid()}.") and seen[0].endswith(".tmp")
    assert [p.name for p in tmp_path.iterdir()] == ["k.npz"]
