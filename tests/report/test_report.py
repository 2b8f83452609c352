"""The paper-reproduction report: built from real smoke runs of the CLI in a temp store."""

import hashlib
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ppps_bench import paper
from ppps_bench.report import paper_reproduction as report
from ppps_bench.report.runs import RunRecord, group_by_model, latest_per_seed
from ppps_bench.report.tables import median_iqr, paired_wilcoxon, ranking_statement, table2_entries

ROOT = Path(__file__).resolve().parents[2]
EXPECTED_FIGURES = (
    "fig04_sensitivity_single_chain.png",
    "fig05_sensitivity_four_chains.png",
    "tracker_fig11_convergence.png",
    "tracker_fig12_prediction_deviation.png",
    "tracker_fig13_trajectory_errors.png",
    "tracker_fig14_error_bars.png",
)


def run_module(*args, cwd, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=os.environ.copy(),
    )


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """2 models x 2 seeds of the smoke experiment as one multirun, through the real CLI."""
    root = tmp_path_factory.mktemp("report_store")
    proc = run_module(
        "ppps_bench",
        "+experiment=smoke",
        "-m",
        "model=woa_rbf,pso_rbf",
        "seed=0,1",
        f"paths.root_dir={root}",
        cwd=root,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root, f"sqlite:///{root}/outputs/mlflow/mlflow.db"


def report_args(uri, out, *extra):
    return [
        "--tracking-uri",
        uri,
        "--run-experiment",
        "smoke",
        "--errors",
        "tracker",
        "--out",
        str(out),
        "--name",
        "smoke_report",
        *extra,
    ]


@pytest.fixture(scope="module")
def built(store):
    """The report, built once by the real ``python -m ppps_bench.report``."""
    root, uri = store
    proc = run_module("ppps_bench.report", *report_args(uri, root / "reports"), cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root / "reports" / "smoke_report", proc


# ---------------------------------------------------------------- the built report
def test_every_figure_is_written_and_non_empty(built):
    out, proc = built
    assert "report written to" in proc.stdout
    for name in EXPECTED_FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
    total = sum(f.stat().st_size for f in out.iterdir())
    assert total < 5 * 1024 * 1024


def test_index_references_every_figure(built):
    out, _ = built
    index = (out / "index.md").read_text(encoding="utf-8")
    referenced = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", index))
    assert referenced == {p.name for p in out.glob("*.png")}
    assert set(EXPECTED_FIGURES) <= referenced


def test_index_content(built):
    out, _ = built
    index = (out / "index.md").read_text(encoding="utf-8")
    for text in (
        "## Table 2",
        "## Figs. 4–5",
        "exactly zero effect",
        "## Error preset `tracker`",
        "WOA-RBF",
        "PSO-RBF",
        "96.2",
        "85.07",
        "Wilcoxon",
        "cannot be checked",  # no RBF runs in the smoke store: the ranking is not asserted
        "seeds**: 0, 1 (2 seeds)",
        "split 100 train / 20 test",
        "trajectory poses for seed ",
    ):
        assert text in index, text
    assert len(re.findall(r"\*\*-?[\d.]+\*\* ≠ -?[\d.]+", index)) == len(
        paper.TABLE2_CONTRADICTIONS
    )


def test_rebuild_is_deterministic(built, store, tmp_path):
    out, _ = built
    _, uri = store
    assert report.main(report_args(uri, tmp_path)) == 0
    again = tmp_path / "smoke_report"
    for name in ["index.md", *EXPECTED_FIGURES]:
        digest = [hashlib.sha256((d / name).read_bytes()).hexdigest() for d in (out, again)]
        assert digest[0] == digest[1], name


# ---------------------------------------------------------------- missing runs
def test_missing_preset_names_the_command(store, tmp_path, capsys):
    _, uri = store
    code = report.main(report_args(uri, tmp_path, "--errors", "paper", "tracker"))
    err = capsys.readouterr().err
    assert code != 0
    assert f"no FINISHED runs with experiment=smoke, errors=paper in {uri}" in err
    assert "run python -m ppps_bench +experiment=smoke errors=paper" in err
    assert not (tmp_path / "smoke_report").exists()


def test_missing_experiment_tag(store, tmp_path, capsys):
    _, uri = store
    args = report_args(uri, tmp_path)
    args[args.index("smoke")] = "paper_comparison"
    assert report.main(args) != 0
    err = capsys.readouterr().err
    assert "no FINISHED runs with experiment=paper_comparison, errors=tracker" in err
    assert "run python -m ppps_bench +experiment=paper_comparison errors=tracker" in err


def test_missing_mlflow_experiment(store, tmp_path, capsys):
    _, uri = store
    assert report.main([*report_args(uri, tmp_path), "--experiment-name", "nope"]) != 0
    err = capsys.readouterr().err
    assert "no MLflow experiment 'nope'" in err and "+experiment=smoke errors=tracker" in err


def test_missing_store(tmp_path, capsys):
    uri = f"sqlite:///{tmp_path}/nothing/mlflow.db"
    assert report.main(report_args(uri, tmp_path)) != 0
    assert "no MLflow tracking store" in capsys.readouterr().err
    assert not (tmp_path / "nothing").exists()


# ---------------------------------------------------------------- pieces
def record(model, seed, start=0, **metrics):
    return RunRecord(
        f"{model}-{seed}-{start}", model, model.lower(), seed, start, "", {}, {}, metrics
    )


def test_latest_per_seed_keeps_the_newest():
    runs = [record("WOARBF", 0, 1), record("WOARBF", 0, 5), record("WOARBF", 1, 2)]
    kept, dropped = latest_per_seed(runs)
    assert dropped == 1 and [(r.seed, r.start_time) for r in kept] == [(0, 5), (1, 2)]


def test_groups_follow_the_paper_order():
    runs = [record(m, 0) for m in ("NoCompensation", "WOARBF", "RBFNetwork", "PSORBF")]
    assert list(group_by_model(runs)) == ["RBF", "PSO-RBF", "WOA-RBF", "no compensation"]


def test_median_iqr_ignores_nan():
    assert median_iqr(np.array([1.0, np.nan, 3.0, 2.0])) == (2.0, 1.5, 2.5)
    assert all(np.isnan(median_iqr(np.array([np.nan]))))


def test_paired_wilcoxon_pairs_by_seed():
    key = "improvement/mean_pose_pct"
    ref = [record("WOARBF", s, **{key: 90.0 + s}) for s in range(8)]
    other = [record("RBFNetwork", s, **{key: 80.0 + s}) for s in range(1, 9)]
    test = paired_wilcoxon(ref, other, key)
    assert test.n == 7 and test.median_difference == pytest.approx(10.0)
    assert test.p_value < 0.05


@pytest.mark.parametrize(
    ("order", "verdict"),
    [
        ((3, 2, 1), "holds"),
        ((2, 3, 1), "not"),
    ],
)
def test_ranking_is_computed(order, verdict):
    key_imp, key_err = "improvement/mean_pose_pct", "after/mean_position_error_mm"
    runs = [
        record(m, s, **{key_imp: 10.0 * v + s, key_err: 1.0 / v})
        for m, v in zip(("WOARBF", "PSORBF", "RBFNetwork"), order, strict=True)
        for s in range(5)
    ]
    text = ranking_statement(group_by_model(runs))
    assert text.count("holds") == (2 if verdict == "holds" else 0)
    assert ("does **not** hold" in text) == (verdict == "not")


def test_table2_mismatches_are_the_documented_ones():
    entries = table2_entries()
    bad = {(i, j) for i, row in enumerate(entries) for j, e in enumerate(row) if e.mismatch}
    assert bad == set(paper.TABLE2_CONTRADICTIONS)
    assert all(entries[i][j].reason == paper.TABLE2_CONTRADICTION_REASONS[i, j] for i, j in bad)
