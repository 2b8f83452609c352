"""The benchmark report: built from the shared CLI store, and its pieces on hand-made runs."""

import re

import numpy as np
import pandas as pd
import pytest

from ppps_bench.report import benchmark, cli
from ppps_bench.report.runs import RunRecord
from ppps_bench.report.tables import floor_ratios, leaderboard_table, thresholds_table

KEY = "after/mean_position_error_mm"


@pytest.fixture(scope="module")
def built(store, tmp_path_factory):
    """The benchmark report of sweep A (kind auto-detected from the experiment name) with the
    store's only learning-curve sweep (auto-selected)."""
    out = tmp_path_factory.mktemp("bench_report")
    args = ["--tracking-uri", store.uri, "--experiment", "benchmark", "--sweep", store.sweep_a]
    assert cli.main([*args, "--out", str(out), "--name", "bench"]) == 0
    return out / "bench"


def logged(store, experiment, sweep):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=store.uri)
    runs = client.search_runs(
        [client.get_experiment_by_name(experiment).experiment_id], f"tags.sweep_id = '{sweep}'"
    )
    return [r for r in runs if "mlflow.parentRunId" in r.data.tags]


def test_files_and_size(built):
    names = {p.name for p in built.iterdir()}
    assert names == {
        "index.md",
        "tracker_critical_difference.png",
        "tracker_error_vs_floor.png",
        "learning_curves.png",
    }
    for name in names - {"index.md"}:
        assert (built / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sum(p.stat().st_size for p in built.iterdir()) < 5 * 1024 * 1024
    index = (built / "index.md").read_text(encoding="utf-8")
    assert set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", index)) == names - {"index.md"}


def test_sections_and_command(built, store):
    index = (built / "index.md").read_text(encoding="utf-8")
    for text in (
        "# Benchmark",
        "## Which method when",
        "## Leaderboards",
        "### Cell preset `tracker`",
        "Friedman test over 2 seeds (blocks) of 3 methods",
        "Holm-adjusted p",
        "Critical-difference diagram",
        "## The paper's metric",
        "## Learning curves",
        "training poses (dataset.n_train)**: 40, 80",
        "a grid point, not interpolated",
        "## Model settings",
        "n_centers=8",
        f"--kind benchmark --tracking-uri {store.uri} --experiment benchmark --cells tracker "
        f"--sweep {store.sweep_a} --learning-curve-experiment learning_curve "
        f"--learning-curve-sweep {store.sweep_lc}",
    ):
        assert text in index, text
    assert "| RBF |" not in index.split("## Learning curves")[0]  # sweep B is not used


def test_leaderboard_is_the_median_over_seeds_sorted(built, store):
    runs = logged(store, "benchmark", store.sweep_a)
    values: dict[str, list[float]] = {}
    for r in runs:
        values.setdefault(r.data.tags["model_label"], []).append(r.data.metrics[KEY])
    medians = {label: float(np.median(v)) for label, v in values.items()}
    index = (built / "index.md").read_text(encoding="utf-8")
    rows = [line for line in index.splitlines() if re.match(r"\| \d+ \| ", line)]
    assert [row.split("|")[2].strip() for row in rows] == sorted(medians, key=medians.get)
    for row in rows:
        cells = [c.strip() for c in row.split("|")]
        assert cells[4].startswith(format(medians[cells[2]], ".3g") + " [")
        assert cells[3] == "2"


def test_learning_curve_thresholds_follow_the_medians(store):
    runs = logged(store, "learning_curve", store.sweep_lc)
    from ppps_bench.report.runs import load_experiment, open_store, select_runs

    children, parents = load_experiment(open_store(store.uri), "learning_curve", store.uri)
    sel = select_runs(children, parents, experiment="learning_curve", unit=cli.learning_curve_unit)
    curves = benchmark.learning_curves(sel)
    for label, curve in curves.curves["tracker"].items():
        assert list(curve.index) == [40, 80]
        for n_train in (40, 80):
            expected = np.median(
                [
                    r.data.metrics[KEY]
                    for r in runs
                    if r.data.tags["model_label"] == label
                    and r.data.params["dataset.n_train"] == str(n_train)
                ]
            )
            assert curve.loc[n_train, "median"] == pytest.approx(expected)
        below = [n for n in (40, 80) if curve.loc[n, "median"] < 0.01]
        assert curves.needed("tracker", label, 0.01) == (min(below) if below else None)


def test_benchmark_with_one_method_skips_the_rank_tests(store, tmp_path):
    args = ["--tracking-uri", store.uri, "--experiment", "benchmark"]
    assert cli.main([*args, "--parent-run-id", store.parent_b, "--out", str(tmp_path)]) == 0
    (index,) = tmp_path.glob("*/index.md")
    text = index.read_text(encoding="utf-8")
    assert index.parent.name == f"benchmark-{store.sweep_b}"
    assert "Friedman test not run: it needs at least 3 models" in text
    assert "critical_difference.png" not in text


# ---------------------------------------------------------------- pieces on hand-made runs
def run(config, seed, cell="tracker", model=None, label=None, **metrics):
    return RunRecord(
        f"{config}-{seed}",
        model or config.upper(),
        config,
        label or config.upper(),
        cell,
        seed,
        metrics=metrics,
    )


def cell_runs(gap, floor=0.0, n=8):
    """best < second by ``gap`` on every seed, a bracket, and a harmful third method."""
    runs = []
    for s in range(n):
        base = 0.01 + 0.001 * s
        common = {"before/mean_position_error_mm": 0.2, FLOOR: floor, "harm/fraction_worse": 0.0}
        runs.append(run("best", s, **common, **{KEY: base, "fit_seconds": 2.0}))
        runs.append(run("second", s, **common, **{KEY: base + gap, "fit_seconds": 1.0}))
        harmful = 0.3 if s < 2 else 0.05
        runs.append(run("third", s, **common, **{KEY: harmful, "fit_seconds": 0.1}))
        runs.append(run("oracle", s, model="Oracle", **common, **{KEY: 0.0}))
    return runs


FLOOR = "floor/mean_position_error_mm"


def test_recommendation_says_significant_or_not_from_the_data():
    strong = benchmark.analyse("tracker", cell_runs(gap=0.005, floor=0.002))
    assert strong.best == "BEST" and list(strong.methods) == ["BEST", "SECOND", "THIRD"]
    text = benchmark.recommendation(strong, None)
    med = np.median([0.01 + 0.001 * s for s in range(8)])
    assert "use **BEST**" in text and f"({med:.3g} mm [" in text
    assert "significantly better than the runner-up SECOND" in text
    assert "1 of 3 methods end worse than uncompensated" in text and "THIRD (2 of 8 seeds)" in text
    ratio = np.median([(0.01 + 0.001 * s) / 0.002 for s in range(8)])
    assert f"{ratio:.3g} × the noise floor" in text
    assert "oracle" not in text.lower()
    # the same best with a runner-up that alternates around it: no significant difference
    runs = cell_runs(gap=0.0)
    for r in runs:
        if r.model_config == "second":
            r.metrics[KEY] += 0.0005 * (-1) ** r.seed
    weak = benchmark.recommendation(benchmark.analyse("tracker", runs), None)
    assert "shows no significant difference from it" in weak
    assert "SECOND fits faster (median 1 s against 2 s for BEST)" in weak
    assert "No positive noise floor" in weak


def test_two_methods_exact_to_round_off_are_not_ranked_by_a_test():
    runs = cell_runs(gap=0.0)
    for r in runs:
        if r.model_config in ("best", "second"):
            r.metrics[KEY] = (3e-13 if r.model_config == "best" else 4e-13) + 1e-15 * r.seed
    text = benchmark.recommendation(benchmark.analyse("paper", runs), None)
    assert "use **BEST**" in text and "both exact to floating-point round-off" in text
    assert "significantly better" not in text
    assert "SECOND fits faster (median 1 s against 2 s for BEST)" in text


def test_recommendation_reports_the_poses_needed():
    result = benchmark.analyse("tracker", cell_runs(gap=0.005))
    grid = (30, 60, 125)
    curve = pd.DataFrame(
        {"median": [0.02, 0.008, 0.004], "q1": 0.0, "q3": 0.0, "seeds": 5}, index=grid
    )
    curves = benchmark.LearningCurves(
        {"tracker": {"BEST": curve}}, {}, {("tracker", "BEST"): "best"}, grid
    )
    text = benchmark.recommendation(result, curves)
    assert "needs 60 training poses to reach 0.01 mm and 125 training poses to reach 0.005" in text
    assert curves.needed("tracker", "BEST", 0.001) is None
    _, rows = thresholds_table({("tracker", "BEST"): {0.01: 60, 0.001: None}}, 125)
    assert rows == [["`tracker`", "BEST", "60", "> 125"]]


def test_floor_ratio_is_per_seed_and_dash_without_a_floor():
    runs = [run("m", 0, **{KEY: 0.01, FLOOR: 0.005}), run("m", 1, **{KEY: 0.03, FLOOR: 0.01})]
    assert floor_ratios(runs) == pytest.approx([2.0, 3.0])
    no_floor = [run("m", 0, **{KEY: 0.01, FLOOR: 0.0}), run("m", 1, **{KEY: 0.02})]
    assert np.isnan(floor_ratios(no_floor)).all()
    _, rows = leaderboard_table({"M": runs, "N": no_floor})
    assert rows[0][9] == "2.5 [2.25, 2.75]" and rows[1][9] == "—"


def test_floor_curve_is_the_median_over_seeds_of_positive_floors():
    runs = []
    for seed, floors in enumerate(((0.004, 0.002), (0.006, 0.002), (0.0, 0.0))):
        for model in ("a", "b"):  # the floor depends on the seed and n_train, not the model
            for n_train, floor in zip((30, 60), floors, strict=True):
                r = run(model, seed, **{KEY: 0.01, FLOOR: floor})
                r.params["dataset.n_train"] = str(n_train)
                runs.append(r)
    curve = benchmark.floor_curve(runs)
    assert curve.to_dict() == pytest.approx({30: 0.005, 60: 0.002})
    assert benchmark.floor_curve([run("a", 0, **{KEY: 0.01})]).empty


@pytest.mark.parametrize(
    ("argv", "kind", "experiment"),
    [
        ([], "paper", "paper_comparison"),
        (["--experiment", "benchmark"], "benchmark", "benchmark"),
        (["--kind", "benchmark"], "benchmark", "benchmark"),
        (["--kind", "paper", "--experiment", "benchmark"], "paper", "benchmark"),
    ],
)
def test_kind_follows_the_experiment(argv, kind, experiment):
    args = cli.parse_args([*argv, "--tracking-uri", "sqlite:///x.db"])
    assert (args.kind, args.experiment) == (kind, experiment)


def test_sweep_and_parent_options_exclude_each_other():
    with pytest.raises(SystemExit):
        cli.parse_args(["--sweep", "a", "--parent-run-id", "b", "--tracking-uri", "x"])


def test_floor_section_draws_the_median_floor_or_says_why_not(tmp_path):
    from ppps_bench.report.floor_section import floor_section

    before = "before/mean_position_error_mm"
    groups = {
        "M": [run("m", s, **{KEY: 0.01 * (s + 1), FLOOR: f, before: 0.2}) for s, f in
              enumerate((0.002, 0.004, 0.009))],
        "N": [run("n", 0, **{KEY: 0.05, before: 0.2})],
    }  # fmt: skip
    text = floor_section("tracker", groups, tmp_path)
    assert "(0.004 mm)" in text  # the median over seeds of the logged floor
    assert (tmp_path / "tracker_error_vs_floor.png").read_bytes()[:4] == b"\x89PNG"
    quiet = {"M": [run("m", 0, cell="paper", **{KEY: 1e-5, FLOOR: 0.0, before: 0.2})]}
    assert "No floor is drawn" in floor_section("paper", quiet, tmp_path)


def test_distinct_values_list_numbers_in_numeric_order():
    from ppps_bench.report.tables import distinct_values

    runs = [run("m", s) for s in range(4)]
    for r, n in zip(runs, ("1100", "130", "600", "130"), strict=True):
        r.params["dataset.n"] = n
    assert distinct_values(runs, "dataset.n") == "130, 600, 1100"
    assert distinct_values(runs, "missing") == "?"


def test_learning_curve_colours_follow_the_model_not_the_panel_order(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from ppps_bench.report import figures

    curve = pd.DataFrame({"median": [0.02, 0.01], "q1": 0.01, "q3": 0.03}, index=[30, 60])
    panels = {"tracker": {"GP": curve, "KC": curve}, "compliant": {"KC": curve, "GP": curve}}
    seen = {}

    def keep(fig, path):
        for ax in fig.axes:
            for line in ax.get_lines():
                if line.get_label() in ("GP", "KC"):
                    seen.setdefault(line.get_label(), set()).add(line.get_color())
        plt.close(fig)
        return path

    monkeypatch.setattr(figures, "_save", keep)
    figures.learning_curve_figure(panels, {}, (0.01,), tmp_path / "lc.png")
    assert len(seen["GP"]) == 1 and len(seen["KC"]) == 1 and seen["GP"] != seen["KC"]
