"""``+experiment=smoke model=X`` runs for every model config, and for plug-in models."""

import re
import subprocess
import sys
import textwrap

import pytest

from ppps_bench.config import conf_options

MODELS = conf_options("model")

PLUGIN = '''
"""A user's own compensator, outside ppps_bench: affine least squares on the poses."""
import numpy as np


class AffineComp:
    def __init__(self, ridge=0.0):
        self.ridge = ridge

    def fit(self, X, Y):
        A = np.hstack([X, np.ones((len(X), 1))])
        self.coef_ = np.linalg.lstsq(A, Y, rcond=None)[0]
        return self

    def predict(self, X):
        return np.hstack([X, np.ones((len(X), 1))]) @ self.coef_
'''


def run_cli(*args, cwd, env=None, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "ppps_bench", *args, f"paths.root_dir={cwd}", "tracking=off"],
        capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout,
    )  # fmt: skip


@pytest.mark.slow
def test_smoke_runs_for_every_model(tmp_path):
    assert {"rbf", "pso_rbf", "woa_rbf", "mlp", "gp", "kinematic_calibration"} <= set(MODELS)
    proc = run_cli("-m", "+experiment=smoke", f"model={','.join(MODELS)}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-4000:]
    done = re.findall(r"\[job \d+/(\d+)\] done (\w+)-tracker-s0 ", proc.stdout)
    assert sorted(name for _, name in done) == sorted(MODELS)
    assert {total for total, _ in done} == {str(len(MODELS))}
    jobs = list(tmp_path.glob("outputs/multiruns/smoke/*/*/job.json"))
    assert len(jobs) == len(MODELS)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    pkg = tmp_path / "mylab"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "models.py").write_text(PLUGIN)
    import os

    return dict(os.environ, PYTHONPATH=str(tmp_path))


@pytest.mark.slow
def test_plugin_model_by_target(tmp_path, plugin):
    proc = run_cli(
        "+experiment=smoke", "model=none", "model._target_=mylab.models.AffineComp",
        "allowed_targets=[ppps_bench.*,mylab.*]", cwd=tmp_path, env=plugin,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "model AffineComp" in proc.stdout


@pytest.mark.slow
def test_plugin_model_from_a_user_config_folder(tmp_path, plugin):
    conf = tmp_path / "myconf"
    (conf / "model").mkdir(parents=True)
    (conf / "model" / "affine.yaml").write_text(
        textwrap.dedent("""\
            _target_: mylab.models.AffineComp
            ridge: 0.0
        """)
    )
    proc = run_cli(
        "+experiment=smoke", "model=affine", f"hydra.searchpath=[file://{conf}]",
        "allowed_targets=[ppps_bench.*,mylab.*]", cwd=tmp_path, env=plugin,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "model AffineComp" in proc.stdout


@pytest.mark.slow  # a subprocess or several
def test_plugin_outside_the_allow_list_is_refused_before_work(tmp_path, plugin):
    proc = run_cli(
        "+experiment=smoke", "model=none", "model._target_=mylab.models.AffineComp",
        cwd=tmp_path, env=plugin,
    )  # fmt: skip
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "model._target_" in lines[0] and "allowed_targets" in lines[0]
    assert not (tmp_path / "data").exists()
