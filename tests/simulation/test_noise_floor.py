"""Noise floor: tracker pose covariance, Cramér–Rao floor, agreement with calibration."""

import warnings

import numpy as np
import pytest

from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.kinematics.trajectories import paper_eq20
from ppps_bench.kinematics.workspace import PoseBox, sample_poses
from ppps_bench.models import KinematicCalibration
from ppps_bench.simulation.cell import Cell
from ppps_bench.simulation.datasets import DatasetSpec, build_dataset
from ppps_bench.simulation.noise_floor import (
    noise_floor,
    tracker_pose_covariance,
    tracker_pose_jacobian,
)
from ppps_bench.simulation.presets import make_cell
from ppps_bench.simulation.scoring import pose_error
from ppps_bench.simulation.tracker import LaserTracker, fit_rigid

DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def traj():
    return paper_eq20(n=150)


@pytest.fixture(scope="module")
def box(traj):
    return PoseBox.around(traj, 0.1)


def tracker_cell(tracker=None, seed=0):
    """The paper cell's nominal mechanism, measured by ``tracker`` (the floor uses nominal only)."""
    nominal = Mechanism.paper()
    return Cell(nominal, nominal, LaserTracker() if tracker is None else tracker)


def some_poses(box, n, seed):
    return sample_poses(box, n, np.random.default_rng(seed))


def test_pose_jacobian_matches_finite_differences_of_the_rigid_fit(box):
    tracker = LaserTracker()
    poses = some_poses(box, 3, 1)
    A = tracker_pose_jacobian(tracker, poses)
    world = tracker.target_points(poses)  # (3, K, 3)
    h = 1e-4  # mm
    fd = np.empty_like(A)
    for j in range(world.shape[1] * 3):
        step = np.zeros(world.shape[1] * 3)
        step[j] = h
        step = step.reshape(-1, 3)
        fd[:, :, j] = (
            fit_rigid(tracker.targets, world + step) - fit_rigid(tracker.targets, world - step)
        ) / (2 * h)
    np.testing.assert_allclose(A, fd, rtol=1e-5, atol=1e-9)


def test_pose_covariance_matches_tracker_monte_carlo(box):
    tracker = LaserTracker(position_mm=(-6000.0, 2000.0, 1800.0))
    poses = some_poses(box, 3, 2)
    n = 20000
    rng = np.random.default_rng(3)
    cov = tracker_pose_covariance(tracker, poses)
    for pose, c in zip(poses, cov, strict=True):
        err = tracker.measure(np.tile(pose, (n, 1)), rng) - pose
        mc = np.cov(err, rowvar=False)
        np.testing.assert_allclose(np.diag(mc), np.diag(c), rtol=0.05)  # ~1% MC error
        sd = np.sqrt(np.diag(c))
        corr_lin, corr_mc = c / np.outer(sd, sd), mc / np.outer(sd, sd)
        assert np.abs(corr_lin - corr_mc).max() < 0.05
    # a distant tracker is noisier: the per-pose covariance follows sigma(d)
    far = tracker_pose_covariance(LaserTracker(position_mm=(-20000.0, 0.0, 1500.0)), poses)
    assert np.all(np.diagonal(far, axis1=1, axis2=2) > np.diagonal(cov, axis1=1, axis2=2))


def test_floor_is_exactly_zero_without_noise(box, traj):
    X = some_poses(box, 200, 4)
    nominal = Mechanism.paper()
    for tracker in (None, LaserTracker(mpe_um=0.0, mpe_um_per_m=0.0)):
        f = noise_floor(Cell(nominal, nominal, tracker), X, traj, np.random.default_rng(0))
        assert f.mean_position_error_mm == 0.0 and f.mean_attitude_error_deg == 0.0
        assert f.rank == 33 and not f.rms_position_error_mm.any()
    f = noise_floor(tracker_cell(), X, traj, np.random.default_rng(0))
    assert f.rank == 33 and 1e-4 < f.mean_position_error_mm < 1e-1


def fisher_pinv(cell, X):
    """``F = sum G^T Sigma_r^-1 G`` formed explicitly, pseudo-inverted by eigh after scaling."""
    G = cell.nominal.drive_error_jacobian(X)
    Jq = cell.nominal.pose_jacobian(X)
    sigma_r = Jq @ tracker_pose_covariance(cell.tracker, X) @ Jq.transpose(0, 2, 1)
    F = np.einsum("nia,nij,njb->ab", G, np.linalg.inv(sigma_r), G)
    d = np.sqrt(np.diag(F))
    d = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
    w, V = np.linalg.eigh(F * np.outer(d, d))
    keep = w > 1e-13 * w.max()
    return (d[:, None] * V[:, keep] / w[keep]) @ (V[:, keep].T * d), G, sigma_r, int(keep.sum())


def test_floor_covariance_matches_an_explicit_fisher_pseudo_inverse(box, traj):
    """Another generalized inverse gives the same trajectory covariance: the error is estimable."""
    cell = tracker_cell()
    X = some_poses(box, 200, 5)
    C, _, _, rank = fisher_pinv(cell, X)
    J = cell.nominal.error_jacobian(traj)
    cov_traj = J[:, :3] @ C @ J[:, :3].transpose(0, 2, 1)
    f = noise_floor(cell, X, traj, np.random.default_rng(0))
    assert rank == f.rank == 33
    np.testing.assert_allclose(
        f.rms_position_error_mm, np.sqrt(np.trace(cov_traj, axis1=1, axis2=2)), rtol=1e-6
    )


def test_floor_is_what_linear_estimators_leave_under_tracker_noise(box, traj):
    """Brute force: noisy tracker data, the linearized GLS / OLS estimate, its trajectory error."""
    cell = tracker_cell()
    X = some_poses(box, 150, 6)
    C, G, sigma_r, _ = fisher_pinv(cell, X)
    Jq = cell.nominal.pose_jacobian(X)
    reps = 300
    noise = cell.tracker.measure(np.tile(X, (reps, 1)), np.random.default_rng(7)) - np.tile(
        X, (reps, 1)
    )
    r = np.einsum("nij,rnj->rni", Jq, noise.reshape(reps, -1, 6))  # residual at the true e
    gain = C @ np.einsum("nkb,nkj->bnj", G, np.linalg.inv(sigma_r)).reshape(72, -1)
    gls = r.reshape(reps, -1) @ gain.T  # F^+ sum G^T Sigma_r^-1 r
    Gs = G.reshape(-1, 72)
    ols = np.linalg.lstsq(Gs, r.reshape(reps, -1).T, rcond=1e-10)[0].T
    J = cell.nominal.error_jacobian(traj)
    f = noise_floor(cell, X, traj, np.random.default_rng(8))
    for est, expected in (
        (gls, f.mean_position_error_mm),
        (ols, f.unweighted_mean_position_error_mm),
    ):
        err = np.linalg.norm(np.einsum("mij,rj->rmi", J[:, :3], est), axis=2).mean(axis=1)
        stderr = err.std(ddof=1) / np.sqrt(reps)
        assert abs(err.mean() - expected) < 4 * stderr + 4 * f.mc_stderr_mm
    assert f.unweighted_mean_position_error_mm > f.mean_position_error_mm


def test_floor_scales_linearly_with_the_tracker_mpe(box, traj):
    X = some_poses(box, 200, 9)
    base = noise_floor(tracker_cell(), X, traj, np.random.default_rng(10))
    double = noise_floor(
        tracker_cell(LaserTracker(mpe_um=30.0, mpe_um_per_m=12.0)),
        X,
        traj,
        np.random.default_rng(10),
    )
    assert double.mean_position_error_mm == pytest.approx(2 * base.mean_position_error_mm, 1e-9)
    assert double.mean_attitude_error_deg == pytest.approx(2 * base.mean_attitude_error_deg, 1e-9)
    np.testing.assert_allclose(double.rms_position_error_mm, 2 * base.rms_position_error_mm, 1e-9)
    # only the constant term doubled: less than twice (the distance term is the larger part at 8 m)
    partial = noise_floor(
        tracker_cell(LaserTracker(mpe_um=30.0)), X, traj, np.random.default_rng(10)
    )
    assert base.mean_position_error_mm < partial.mean_position_error_mm
    assert partial.mean_position_error_mm < 1.9 * base.mean_position_error_mm


def test_noise_multiplier_is_both_mpe_terms_times_it(box, traj):
    """``noise_multiplier=2`` is the tracker with both MPE terms doubled (the stress sweep's
    x2), and 1 changes nothing."""
    X = some_poses(box, 120, 9)
    doubled = noise_floor(
        tracker_cell(LaserTracker(mpe_um=30.0, mpe_um_per_m=12.0)),
        X,
        traj,
        np.random.default_rng(3),
    )
    multiplied = noise_floor(
        tracker_cell(LaserTracker(noise_multiplier=2.0)), X, traj, np.random.default_rng(3)
    )
    assert multiplied.mean_position_error_mm == pytest.approx(doubled.mean_position_error_mm, 1e-12)
    d = np.linspace(1000.0, 9000.0, 5)
    np.testing.assert_array_equal(
        LaserTracker(noise_multiplier=1.0).sigma_mm(d), LaserTracker().sigma_mm(d)
    )
    assert LaserTracker(noise_multiplier=0.0).noise_free


def test_more_training_poses_lower_the_floor_as_inverse_sqrt_n(box, traj):
    cell = tracker_cell()
    few = noise_floor(cell, some_poses(box, 100, 11), traj, np.random.default_rng(0))
    many = noise_floor(cell, some_poses(box, 400, 12), traj, np.random.default_rng(0))
    assert few.mean_position_error_mm / many.mean_position_error_mm == pytest.approx(2.0, rel=0.15)


def test_noise_floor_validates_n_draws(box, traj):
    with pytest.raises(ValueError, match="n_draws"):
        noise_floor(tracker_cell(), some_poses(box, 50, 0), traj, np.random.default_rng(0), 1)


@pytest.mark.slow
def test_kinematic_calibration_attains_the_floor_on_the_tracker_preset(traj):
    """Per seed the error is one noise realization (~30% spread): compare the 8-seed mean."""
    ratios = []
    for seed in range(8):
        cell = make_cell("tracker", seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = build_dataset(cell, DatasetSpec(n=250, n_train=200, limits="off"), seed, traj)
        model = KinematicCalibration(cell.nominal).fit(ds.X_train, ds.Y_train)
        err = pose_error(cell, traj, model.predict(traj), limits="off")
        floor = noise_floor(cell, ds.X_train, traj, np.random.default_rng(seed), n_draws=500)
        ratios.append(np.linalg.norm(err[:, :3], axis=1).mean() / floor.mean_position_error_mm)
    assert 0.8 < np.mean(ratios) < 1.35
