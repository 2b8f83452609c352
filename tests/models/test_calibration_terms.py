"""Kinematic calibration's optional terms, weighting and robust loss, on noise-free synthetic
data from a forward model of each term written here (ppps_bench/models/calibration.py)."""

import numpy as np
import pytest

from ppps_bench.kinematics.mechanism import Mechanism
from ppps_bench.kinematics.rotations import angles_from_rotation, rotation_matrix
from ppps_bench.kinematics.structural_errors import BLOCKS
from ppps_bench.models import HybridCompensator, KinematicCalibration, PolynomialRidge

from synthetic import random_errors, random_poses

DEG = np.pi / 180.0
H = 1055.0
NOMINAL = Mechanism.paper()
#: 3-2-1 actuation: the chain (0-based) of each drive dx1 dy1 dy2 dz1 dz2 dz3, and the columns
CHAIN = np.array([0, 0, 1, 0, 1, 2])
COLUMN = np.array([False, False, False, True, True, True])


def thermal_drives(true, P, temperature, k):
    """Each driven joint shorter by ``k_chain (T - 20) d``, d its coordinate from the base point
    (home coordinate + reading: H + z for a column, -1000 or 990 mm + reading for a guide)."""
    q = true.inverse_kinematics(P, limits="off")
    l1, l2 = (5960.0 - 3980.0) / 2, (4682.0 - 2682.0) / 2
    home = np.array([-l2, l1, l1, H, H, H])  # dx1 (+,-), dy1 (+,-), dy2 (-,-), columns
    length = q + home
    return q - k[CHAIN] * (temperature - 20.0)[:, None] * length


def load_shares(P, com_local):
    """Statics of a rigid plate on four equal springs at the nominal supports: the minimum-norm
    reactions (N, 4) with sum F = 1 and sum F (x, y) = CoM (x, y), a pseudo-inverse per row."""
    R = rotation_matrix(P[:, 3:] * DEG)
    lam = NOMINAL.geometry.platform_points
    out = np.empty((len(P), 4))
    for i in range(len(P)):
        xy = (P[i, :3] + lam @ R[i].T)[:, :2]
        com = P[i, :3] + R[i] @ com_local[i]
        A = np.vstack([np.ones(4), xy.T])
        out[i] = np.linalg.pinv(A) @ np.array([1.0, com[0], com[1]])
    return out


def compliant_drives(true, P, mass, com_local, c):
    """Each driven column longer by ``c_chain F_chain (H + dz) / H``."""
    q = true.inverse_kinematics(P, limits="off")
    force = mass[:, None] * 9.80665 * load_shares(P, com_local)  # kN
    sink = c[CHAIN[COLUMN]] * force[:, CHAIN[COLUMN]] * (H + q[:, COLUMN]) / H
    q[:, COLUMN] += sink
    return q


def measured(P, frame):
    """``T o P``: the poses as a tracker with frame error ``(t, theta)`` reports them."""
    RT = rotation_matrix(frame[None, 3:] * DEG)[0]
    R = RT @ rotation_matrix(P[:, 3:] * DEG)
    return np.hstack([P[:, :3] @ RT.T + frame[:3], angles_from_rotation(R) / DEG])


def drive_error_on(model, X, q_true):
    """Largest |predicted - true| drive error, mm, for commands X in the base frame."""
    truth = q_true - NOMINAL.inverse_kinematics(X[:, :6], limits="off")
    return np.abs(model.predict(X) - truth).max()


@pytest.fixture(scope="module")
def truth():
    rng = np.random.default_rng(21)
    return NOMINAL.with_errors(random_errors(rng)), rng


def test_thermal_term_recovers_coefficients_and_drives(truth):
    true, rng = truth
    k = np.array([11.5e-6, 12.5e-6, 13.0e-6])  # 1/K, structural steel
    P, T = random_poses(rng, 300), rng.uniform(15.0, 30.0, 300)
    Y = thermal_drives(true, P, T, k) - NOMINAL.inverse_kinematics(P, limits="off")
    fresh, hot = random_poses(rng, 200), rng.uniform(30.0, 35.0, 200)  # warmer than training
    q_fresh = thermal_drives(true, fresh, hot, k)

    geometric = KinematicCalibration().fit(P, Y)
    assert drive_error_on(geometric, fresh, q_fresh) > 1e-2
    model = KinematicCalibration(terms=["thermal"]).fit(np.column_stack([P, T]), Y)
    assert model.__sklearn_tags__().input_tags.context == ("temperature_c",)
    assert drive_error_on(model, np.column_stack([fresh, hot]), q_fresh) < 1e-6
    np.testing.assert_allclose(model.extension_, k, rtol=1e-6)
    assert model.extension_names_ == tuple(f"thermal_k{c}_per_K" for c in (1, 2, 3))
    assert model.term_rank_ == {"geometric": geometric.rank_, "thermal": 3}
    assert model.rank_ == geometric.rank_ + 3
    assert model.singular_values_.shape == (75,)


def test_thermal_at_one_temperature_is_a_scale_error_of_the_geometry(truth):
    true, rng = truth
    P = random_poses(rng, 200)
    T = np.full(200, 26.0)
    Y = thermal_drives(true, P, T, np.full(3, 12e-6)) - NOMINAL.inverse_kinematics(P, limits="off")
    model = KinematicCalibration(terms=("thermal",)).fit(np.column_stack([P, T]), Y)
    assert model.term_rank_["thermal"] == 0  # the geometry keeps what it shares
    assert np.all(model.extension_ == 0.0)
    assert model.residual_rms_ < 1e-9  # and explains the data at that temperature


def test_compliance_term_recovers_coefficients_and_drives(truth):
    true, rng = truth
    c = np.array([4.0e-4, 4.5e-4, 3.5e-4])  # mm/kN
    n = 300
    P = random_poses(rng, n)
    blocks = np.array([[30.0, 200.0, -300.0, 1500.0], [90.0, -400.0, 100.0, 2500.0]])
    load = blocks[rng.integers(0, 2, n)]
    Y = compliant_drives(true, P, load[:, 0], load[:, 1:], c)
    Y -= NOMINAL.inverse_kinematics(P, limits="off")
    fresh = random_poses(rng, 200)
    new_load = np.tile([150.0, 100.0, 250.0, 2000.0], (200, 1))  # a block not in training
    q_fresh = compliant_drives(true, fresh, new_load[:, 0], new_load[:, 1:], c)

    geometric = KinematicCalibration().fit(P, Y)
    assert drive_error_on(geometric, fresh, q_fresh) > 1e-2
    model = KinematicCalibration(terms=["compliance"], max_nfev=200).fit(np.hstack([P, load]), Y)
    context = ("mass_t", "com_x_mm", "com_y_mm", "com_z_mm")
    assert model.__sklearn_tags__().input_tags.context == context
    assert drive_error_on(model, np.hstack([fresh, new_load]), q_fresh) < 1e-6
    np.testing.assert_allclose(model.extension_, c, rtol=1e-6)
    assert model.term_rank_ == {"geometric": geometric.rank_, "compliance": 3}


def rigidly_moved(errors, frame):
    """The structural errors of the mechanism moved by ``x -> R x + t``: base points
    ``t + R (A + dM)``, axes ``R E`` (E = I + dE), the rest unchanged."""
    t, R = frame[:3], rotation_matrix(frame[None, 3:] * DEG)[0]
    out = errors.copy()
    A = NOMINAL.geometry.base_points
    dM = errors[BLOCKS["dM"][0]].reshape(4, 3)
    out[BLOCKS["dM"][0]] = (t + (A + dM) @ R.T - A).ravel()
    for k, block in enumerate(("dex", "dey", "dez")):
        axis = np.eye(3)[k] + errors[BLOCKS[block][0]].reshape(4, 3)
        out[BLOCKS[block][0]] = (axis @ R.T - np.eye(3)[k]).ravel()
    return out


def test_registration_is_exactly_a_rigid_motion_of_the_base(truth):
    true, rng = truth
    frame = np.array([0.05, -0.03, 0.02, 0.002, -0.001, 0.003])  # mm, deg
    P = random_poses(rng, 300)
    X = measured(P, frame)
    q = true.inverse_kinematics(P, limits="off")
    Y = q - NOMINAL.inverse_kinematics(X, limits="off")
    # the same data from a mechanism without frame error, moved rigidly (module doc)
    moved = NOMINAL.with_errors(rigidly_moved(true.errors.to_vector(), frame))
    np.testing.assert_allclose(moved.inverse_kinematics(X, limits="off"), q, atol=1e-9)

    fresh = random_poses(rng, 200)
    q_fresh = true.inverse_kinematics(fresh, limits="off")
    geometric = KinematicCalibration().fit(X, Y)
    assert geometric.residual_rms_ < 1e-9
    assert drive_error_on(geometric, fresh, q_fresh) > 1e-2  # it compensates the wrong frame
    model = KinematicCalibration(terms=["registration"]).fit(X, Y)
    assert model.term_rank_ == {"geometric": geometric.rank_, "registration": 0}
    assert np.all(model.extension_ == 0.0) and model.extension_.shape == (6,)
    np.testing.assert_allclose(model.predict(fresh), geometric.predict(fresh), atol=1e-9)


def test_a_pure_frame_error_is_identified_as_a_rigidly_moved_base():
    """With the geometry exact, the frame error is all there is, and the geometry (which keeps
    what it shares with a term) takes it as a rigid motion of the base."""
    rng = np.random.default_rng(22)
    frame = np.array([0.2, -0.1, 0.05, 0.004, 0.003, -0.002])
    P = random_poses(rng, 200)
    X = measured(P, frame)
    Y = NOMINAL.inverse_kinematics(P, limits="off") - NOMINAL.inverse_kinematics(X, limits="off")
    model = KinematicCalibration(terms=["registration"]).fit(X, Y)
    # the geometry absorbs the frame: the identified mechanism is the rigidly moved one
    assert model.residual_rms_ < 1e-9
    moved = NOMINAL.with_errors(rigidly_moved(np.zeros(72), frame))
    fresh = random_poses(rng, 100)
    q = moved.inverse_kinematics(fresh, limits="off")
    assert drive_error_on(model, fresh, q) < 1e-6


def test_tracker_weighting_is_the_generalized_least_squares():
    from ppps_bench.simulation import LaserTracker
    from ppps_bench.simulation.noise_floor import tracker_pose_covariance

    rng = np.random.default_rng(23)
    tracker = LaserTracker()
    P = random_poses(rng, 200)
    Jq = NOMINAL.pose_jacobian(P)
    sigma = Jq @ tracker_pose_covariance(tracker, P) @ Jq.transpose(0, 2, 1)
    L = np.linalg.cholesky(sigma)
    # e = 0 plus tracker noise, scaled down so that the problem is linear to ~1e-5 of the gap
    Y = 1e-4 * np.einsum("nij,nj->ni", L, rng.standard_normal((200, 6)))

    J = NOMINAL.drive_error_jacobian(P)  # the linearized problem Y ~ J e
    B = KinematicCalibration().fit(P, Y).basis_
    W = np.linalg.solve(L, J @ B).reshape(-1, B.shape[1])
    theta_gls = np.linalg.lstsq(W, np.linalg.solve(L, Y[..., None])[..., 0].ravel(), rcond=None)
    theta_ols = np.linalg.lstsq(J.reshape(-1, 72) @ B, Y.ravel(), rcond=None)
    gls, ols = J @ (B @ theta_gls[0]), J @ (B @ theta_ols[0])

    weighted = KinematicCalibration(weighting="tracker", tracker=tracker).fit(P, Y)
    plain = KinematicCalibration().fit(P, Y)
    gap = np.abs(gls - ols).max()
    assert gap > 0.1 * np.abs(gls).max()
    assert np.abs(J @ weighted.errors_ - gls).max() < 1e-3 * gap
    assert np.abs(J @ plain.errors_ - ols).max() < 1e-3 * gap
    # the default, weighting=auto: generalized least squares when a noisy tracker is declared
    auto = KinematicCalibration(tracker=tracker).fit(P, Y)
    assert auto.weighting_ == "tracker" and plain.weighting_ == "none"
    np.testing.assert_allclose(auto.errors_, weighted.errors_, rtol=1e-9, atol=1e-12)
    quiet = KinematicCalibration(tracker=LaserTracker(mpe_um=0.0, mpe_um_per_m=0.0)).fit(P, Y)
    assert quiet.weighting_ == "none"


def test_soft_l1_ignores_one_percent_of_gross_shots(truth):
    true, rng = truth
    P = random_poses(rng, 200)
    X = P.copy()
    gross = rng.choice(200, 2, replace=False)
    direction = rng.standard_normal((2, 3))
    X[gross, :3] += 5.0 * direction / np.linalg.norm(direction, axis=1, keepdims=True)
    Y = true.inverse_kinematics(P, limits="off") - NOMINAL.inverse_kinematics(X, limits="off")
    fresh = random_poses(rng, 200)
    q_fresh = true.inverse_kinematics(fresh, limits="off")

    linear = KinematicCalibration().fit(X, Y)
    assert drive_error_on(linear, fresh, q_fresh) > 1e-2
    robust = KinematicCalibration(loss="soft_l1", f_scale=1e-3, max_nfev=300).fit(X, Y)
    assert drive_error_on(robust, fresh, q_fresh) < 1e-3
    huber = KinematicCalibration(loss="huber", f_scale=1e-3, max_nfev=300).fit(X, Y)
    assert drive_error_on(huber, fresh, q_fresh) < 1e-3


def test_all_terms_together_and_the_tags():
    model = KinematicCalibration(terms=("compliance", "registration", "thermal"))
    assert model.__sklearn_tags__().input_tags.context == (
        "temperature_c",
        "mass_t",
        "com_x_mm",
        "com_y_mm",
        "com_z_mm",
    )
    assert KinematicCalibration().__sklearn_tags__().input_tags.context == ()


def test_missing_context_and_bad_options_are_refused(truth):
    true, rng = truth
    P = random_poses(rng, 100)
    Y = true.inverse_kinematics(P, limits="off") - NOMINAL.inverse_kinematics(P, limits="off")
    with pytest.raises(ValueError, match=r"shape \(N, 7\).*context \['temperature_c'\]"):
        KinematicCalibration(terms=["thermal"]).fit(P, Y)
    with pytest.raises(ValueError, match=r"^terms must be distinct terms among.*'wind'"):
        KinematicCalibration(terms=["thermal", "wind"]).fit(P, Y)
    with pytest.raises(ValueError, match=r"^terms must be distinct"):
        KinematicCalibration(terms=["thermal", "thermal"]).fit(P, Y)
    with pytest.raises(ValueError, match=r"weighting='tracker' needs tracker"):
        KinematicCalibration(weighting="tracker").fit(P, Y)
    with pytest.raises(ValueError, match="loss"):
        KinematicCalibration(loss="cauchy").fit(P, Y)
    fitted = KinematicCalibration(terms=["thermal"]).fit(
        np.column_stack([P, np.full(100, 20.0)]), Y
    )
    with pytest.raises(ValueError, match="expecting 7 features"):
        fitted.predict(P)


def test_persistence_round_trip_with_terms(truth, tmp_path):
    true, rng = truth
    P, T = random_poses(rng, 150), rng.uniform(15.0, 30.0, 150)
    load = np.tile([60.0, 0.0, 0.0, 1500.0], (150, 1))
    X = np.hstack([P, T[:, None], load])
    Y = thermal_drives(true, P, T, np.full(3, 12e-6)) - NOMINAL.inverse_kinematics(P, limits="off")
    model = KinematicCalibration(terms=["thermal", "compliance"], max_nfev=200).fit(X, Y)
    path = model.save(tmp_path / "calibration.joblib")
    loaded = KinematicCalibration.load(path)
    assert loaded.get_params()["terms"] == ["thermal", "compliance"]
    assert loaded.term_rank_ == model.term_rank_
    np.testing.assert_allclose(loaded.predict(X), model.predict(X), rtol=1e-12, atol=0)


def test_hybrid_context_is_the_union_and_each_part_gets_its_columns(truth, tmp_path):
    true, rng = truth
    P, T = random_poses(rng, 120), rng.uniform(15.0, 30.0, 120)
    t = np.sort(rng.uniform(0.0, 3600.0, 120))
    Y = thermal_drives(true, P, T, np.full(3, 12e-6)) - NOMINAL.inverse_kinematics(P, limits="off")
    hybrid = HybridCompensator(
        KinematicCalibration(terms=["thermal"]),
        PolynomialRidge(degree=1),
        context=["timestamp", "temperature_c"],
    )
    assert hybrid.__sklearn_tags__().input_tags.context == ("temperature_c", "timestamp")
    X = np.column_stack([P, T, t])
    hybrid.fit(X, Y)
    assert hybrid.calibration_.n_features_in_ == 7
    assert hybrid.residual_.n_features_in_ == 8  # poses, timestamp, temperature_c
    assert np.abs(hybrid.predict(X) - Y).max() < 1e-6
    loaded = HybridCompensator.load(hybrid.save(tmp_path / "hybrid.joblib"))
    np.testing.assert_allclose(loaded.predict(X), hybrid.predict(X), rtol=1e-12, atol=0)
    with pytest.raises(ValueError, match=r"shape \(N, 8\)"):
        hybrid.fit(X[:, :7], Y)
    plain = HybridCompensator(KinematicCalibration(max_nfev=5), PolynomialRidge(degree=1))
    assert plain.__sklearn_tags__().input_tags.context == ()
    for bad in (["timestamp", "timestamp"], ["temperature_f"]):
        with pytest.raises(ValueError, match=r"^context must be distinct columns among"):
            HybridCompensator(residual=PolynomialRidge(), context=bad).fit(X[:, :6], Y)
