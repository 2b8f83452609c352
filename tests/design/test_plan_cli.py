"""The plan of a cell (limits, blind to the trajectory) and ``python -m ppps_bench.design``."""

import warnings
from dataclasses import replace

import numpy as np
import pytest

from ppps_bench.config import compose
from ppps_bench.design.cli import main
from ppps_bench.design.plan import plan
from ppps_bench.design.poses import design_poses
from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.kinematics.trajectories import load_csv, save_csv
from ppps_bench.pipeline.experiment import build_components


@pytest.fixture(scope="module")
def base():
    return plan("tracker", 12, "d_optimal", 200, seed=0)


def test_a_design_never_picks_a_pose_outside_the_limits(base):
    mech = Mechanism.paper()
    assert mech.within_limits(base.candidates).all()
    assert mech.within_limits(base.poses).all()
    assert len(base.poses) == 12 and len(np.unique(base.poses, axis=0)) == 12
    # a user's candidates: the ones outside the limits are dropped, never chosen
    outside = base.candidates[:40].copy()
    outside[:, 0] += 3000.0
    mixed = np.vstack([outside, base.candidates])
    assert not mech.within_limits(outside).any()
    p = plan("tracker", 12, "d_optimal", seed=0, candidates=mixed)
    assert p.dropped == 40 and mech.within_limits(p.poses).all()


def test_the_design_does_not_read_the_verification_trajectory(base):
    overrides = (["trajectory.n=77"], ["trajectory=paper_eq20"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base_traj = build_components(compose(["cell=tracker"])).trajectory
        for extra in overrides:
            other = build_components(compose(["cell=tracker", *extra])).trajectory
            assert other.shape != base_traj.shape or not np.allclose(other, base_traj)
            again = plan("tracker", 12, "d_optimal", 200, seed=0, overrides=extra)
            assert np.array_equal(again.poses, base.poses)
            assert np.array_equal(again.candidates, base.candidates)
    # while the seed does change it
    assert not np.array_equal(plan("tracker", 12, "d_optimal", 200, seed=1).poses, base.poses)


def test_the_design_beats_the_uniform_design_it_prints(base):
    assert base.criteria["log_det"] > base.uniform_criteria["log_det"]
    assert sorted(base.route.order.tolist()) == list(range(12))


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_writes_the_ordered_poses(tmp_path, capsys):
    out = tmp_path / "poses.csv"
    args = ["--n", "10", "--candidates", "150", "--criterion", "a_optimal", "--out", str(out)]
    code, text, err = run(capsys, *args)
    assert code == 0, err
    poses = load_csv(out)
    assert poses.shape == (10, 6) and Mechanism.paper().within_limits(poses).all()
    for key in ("log_det", "trace_inv", "condition", "o1", "o5"):
        assert key in text
    assert "uniform" in text
    code, _, _ = run(capsys, *args, "--force")
    assert code == 0
    np.testing.assert_allclose(load_csv(out), poses, rtol=1e-9)
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize(
    ("argv", "option", "allowed"),
    [
        (["--n", "10", "--criterion", "g_optimal"], "--criterion", "d_optimal"),
        (["--n", "600", "--candidates", "500"], "--n", "<= 500"),
        (["--n", "0"], "--n", ">= 1"),
        (["--n", "ten"], "--n", ">= 1"),
        (["--n", "10", "--cell", "nowhere"], "--cell", "tracker"),
        (["--n", "10", "--seed", "-1"], "--seed", ">= 0"),
        (["--n", "10", "--bogus", "1"], "--bogus", "unrecognized"),
    ],
)
def test_cli_refuses_bad_options_in_one_line(tmp_path, capsys, argv, option, allowed):
    out = tmp_path / "poses.csv"
    code, _, err = run(capsys, *argv, "--out", str(out))
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert option in err and allowed in err
    assert not out.exists()


def test_cli_refuses_an_existing_out_without_force(tmp_path, capsys):
    out = tmp_path / "poses.csv"
    out.write_text("keep me")
    code, _, err = run(capsys, "--n", "10", "--out", str(out))
    assert code == 2 and "--out" in err and "--force" in err
    assert len(err.strip().splitlines()) == 1
    assert out.read_text() == "keep me"


@pytest.mark.parametrize("option", ["--region", "--candidates-csv"])
def test_cli_refuses_a_bad_pose_file(tmp_path, capsys, option):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n1,2,3\n")
    out = tmp_path / "poses.csv"
    code, _, err = run(capsys, "--n", "10", option, str(bad), "--out", str(out))
    assert code == 2 and option in err and "x,y,z,alpha,beta,gamma" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_cli_refuses_more_poses_than_the_candidate_file_holds(tmp_path, capsys, base):
    cands = tmp_path / "cands.csv"
    save_csv(cands, base.candidates[:8])
    code, _, err = run(
        capsys, "--n", "10", "--candidates-csv", str(cands), "--out", str(tmp_path / "p.csv")
    )
    assert code == 2 and "--n" in err and "--candidates-csv" in err


def test_design_poses_is_the_plans_design(base):
    """The dataset's entry point chooses what the CLI writes, from the nominal mechanism and
    the tracker's noise model (a registration frame error drawn for the campaign is ignored)."""
    components = build_components(compose(["cell=tracker"]))
    mech, tracker = components.mechanism, components.cell_spec.tracker
    box = components.dataset_spec.resolve_box(mech)
    poses = design_poses(mech, tracker, box, 12, "d_optimal", 200, 0)
    np.testing.assert_array_equal(poses, base.poses)
    registered = replace(tracker, frame_error=(1.0, -2.0, 0.5, 0.01, 0.0, -0.02))
    again = design_poses(mech, registered, box, 12, "d_optimal", 200, 0)
    np.testing.assert_array_equal(again, base.poses)


def test_a_designed_dataset_is_one_plan_for_every_seed_and_is_cached(base, tmp_path):
    """The design follows ``dataset.design_seed``, never the experiment seed: seeds 0 and 1
    measure the same poses on different cells; a cached design is read back, a damaged cache
    file is computed again."""
    from ppps_bench.simulation.datasets import DESIGNS_DIR, DatasetSpec, build_dataset
    from ppps_bench.simulation.presets import make_cell

    spec = DatasetSpec(
        n=40, n_train=12, box="paper_eq20_feasible", region="reachable", limits="strict",
        design="d_optimal", candidates=200,
    )  # fmt: skip
    cells = [make_cell("tracker", s) for s in (0, 1)]
    first = build_dataset(cells[0], spec, 0, cache_dir=tmp_path)
    other = build_dataset(cells[1], spec, 1, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.ideal[first.train_idx], base.poses)
    np.testing.assert_array_equal(other.ideal[other.train_idx], base.poses)
    assert not np.array_equal(first.measured[first.train_idx], other.measured[other.train_idx])
    (cached,) = (tmp_path / DESIGNS_DIR).glob("*.npy")
    np.testing.assert_array_equal(np.load(cached), base.poses)
    cached.write_bytes(b"damaged")
    spec_again = replace(spec, n=41)  # a new dataset key: the design is looked up again
    again = build_dataset(cells[0], spec_again, 0, cache_dir=tmp_path)
    np.testing.assert_array_equal(again.ideal[again.train_idx], base.poses)
    np.testing.assert_array_equal(np.load(cached), base.poses)
    moved = build_dataset(cells[0], replace(spec, design_seed=1), 0)
    assert not np.array_equal(moved.ideal[moved.train_idx], base.poses)


def test_a_design_chooses_among_a_users_candidates_csv(base, tmp_path):
    """``dataset.candidates_path``: the design chooses among the CSV's poses inside the limits
    (those outside dropped); a missing file, or one with a uniform design, is refused naming
    the key before any work."""
    from ppps_bench.pipeline.errors import ConfigError
    from ppps_bench.simulation.datasets import build_dataset
    from ppps_bench.simulation.presets import make_cell

    outside = base.candidates[:15].copy()
    outside[:, 1] += 3000.0
    path = tmp_path / "candidates.csv"
    save_csv(path, np.vstack([outside, base.candidates]))
    overrides = [
        "cell=tracker", "model=kinematic_calibration", "dataset.design=d_optimal",
        f"dataset.candidates_path={path}",
        "dataset.n=40", "dataset.n_train=12",
    ]  # fmt: skip
    spec = build_components(compose(overrides)).dataset_spec
    ds = build_dataset(make_cell("tracker", 0), spec, 0, cache_dir=tmp_path / "cache")
    train = ds.ideal[ds.train_idx]
    # the same candidates (to the CSV's 10 digits), so the same design as the plan over them
    np.testing.assert_allclose(train, base.poses, rtol=1e-8, atol=1e-6)
    again = build_dataset(make_cell("tracker", 0), spec, 0, cache_dir=tmp_path / "cache")
    np.testing.assert_array_equal(again.ideal[again.train_idx], train)
    header = tmp_path / "header.csv"
    header.write_text("a,b,c\n1,2,3\n")
    few = tmp_path / "few.csv"
    save_csv(few, np.vstack([outside, base.candidates[:5]]))
    for bad, words in (
        ([f"dataset.candidates_path={tmp_path / 'none.csv'}"], "readable CSV"),
        (["dataset.design=uniform"], "null unless a design"),
        ([f"dataset.candidates_path={header}"], "want a CSV with header"),
        ([f"dataset.candidates_path={few}"], "5 of its 20 poses lie inside the limits"),
    ):
        with pytest.raises(ConfigError, match=r"dataset\.candidates_path") as info:
            build_components(compose([*overrides, *bad]))
        assert words in str(info.value)
