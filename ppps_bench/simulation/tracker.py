"""Laser-tracker measurement of the platform pose from targets on the block.

Position noise follows a tracker's published maximum permissible error,
``MPE(d) = mpe_um + mpe_um_per_m * d`` (default ±15 µm + 6 µm/m, the Leica AT960 class spec).
We read the MPE as a 2-sigma bound on each coordinate of a measured point, so every target
coordinate gets Gaussian noise with ``sigma = MPE(d) / 2`` at the target's own distance d from
the tracker.

The attitude is not measured directly: the tracker measures ``K >= 3`` targets fixed on the
block, and the pose is the least-squares rigid fit (Kabsch/SVD) of their nominal positions to
the measured points. The attitude noise follows from that fit: for K targets at RMS radius r
from their centroid it is about ``sigma / (r sqrt(K))`` rad per axis, and the position noise
about ``sigma / sqrt(K)``; a test checks both against a Monte Carlo.

**Registration.** The tracker's frame is registered to the base by measuring ``nests_mm``
(reference nests at surveyed base coordinates ``n_k``) with its own noise and fitting the rigid
transform from the measured nests onto the nominal ones (:func:`fit_rigid`). What that fit
leaves wrong is :attr:`LaserTracker.frame_error` ``E = (t, theta)``, the pose of the true base
frame in the frame the tracker believes is the base: a point at true base coordinates ``x`` is
reported at ``R(theta) x + t`` (Eq. 2 angles), so a pose ``P = (p, R_P)`` is reported as
``E o P = (R(theta) p + t, R(theta) R_P)``, the same 6-DoF error on every pose of the campaign.
The noise is added after the mapping (isotropic per coordinate, the same law as before it).
For K nests of per-coordinate sigma at RMS radius r from their centroid, the translation error at
the centroid is about ``sigma / sqrt(K)`` and the rotation about ``sigma / (r sqrt(K))`` rad.

**Gross errors.** A share ``gross_fraction`` of the shots (one shot = the K targets of one
pose) has one target, drawn uniformly, displaced by ``gross_mm`` in a uniformly random
direction: an SMR seated on swarf or weld spatter, knocked in its nest, or a beam break
re-acquired on a displaced target. Such a point violates the MPE of ISO 10360-10:2021 /
VDI/VDE 2617-10 by far; the size and the fraction are engineering assumptions (conf/cell).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from numbers import Real
from typing import ClassVar, Self

import numpy as np

from ppps_bench.axes import POSE_AXES, POSE_UNITS, POSE_WHAT
from ppps_bench.checks import Interval, ParameterError, as_batch, validate
from ppps_bench.kinematics.rotations import (
    angles_from_rotation,
    frame_map,
    rotation_and_derivatives,
    rotation_matrix,
)

DEG = np.pi / 180.0
#: the largest MPE term, µm (and µm per m): a tracker 10^4 times worse than a laser tracker's
#: ±15 µm measures nothing of sub-millimetre errors (and 1e300 overflows the noise)
MAX_MPE_UM = 1e5
#: the largest gross-error size, mm: a displaced target beyond 10 m is no longer on the block
MAX_GROSS_MM = 1e4
#: the largest noise multiplier: 100 x the class spec is no longer a laser tracker
MAX_NOISE_MULTIPLIER = 100.0
#: the names of :attr:`LaserTracker.frame_error`'s six components
FRAME_ERROR_NAMES = tuple(f"frame_{a}_{u}" for a, u in zip(POSE_AXES, POSE_UNITS, strict=True))

#: default targets: the four block corners above the spherical joints, in the moving frame, mm
CORNER_TARGETS = (
    (1341.0, -1990.0, 0.0),
    (-1341.0, -1990.0, 0.0),
    (-1341.0, 1990.0, 0.0),
    (1341.0, 1990.0, 0.0),
)


@dataclass(frozen=True)
class LaserTracker:
    """Tracker at ``position_mm`` (fixed frame) measuring ``targets_mm`` (moving frame).

    ``nests_mm``: reference nests (K >= 3, not collinear) in the base frame, mm; empty: the
    tracker is perfectly registered. ``gross_fraction`` in [0, 1] and ``gross_mm``: the share
    of gross shots and their size (module doc). ``frame_error`` (6,) [mm, deg], drawn by
    :meth:`realize`: the pose of the true base frame in the tracker's believed base frame
    (true base coordinates -> reported coordinates); ``None``: none. ``noise_multiplier``
    scales every sigma (the stress sweep's x2: a tracker or setup twice as noisy as its spec).
    """

    mpe_um: float = 15.0
    mpe_um_per_m: float = 6.0
    position_mm: Sequence[float] = (-8000.0, 0.0, 1500.0)
    targets_mm: Sequence[Sequence[float]] = field(default=CORNER_TARGETS)
    nests_mm: Sequence[Sequence[float]] | None = ()
    gross_fraction: float = 0.0
    gross_mm: float = 0.0
    frame_error: Sequence[float] | None = None
    noise_multiplier: float = 1.0

    _parameter_constraints: ClassVar[dict] = {
        "mpe_um": [Interval(Real, 0, MAX_MPE_UM, closed="both")],
        "mpe_um_per_m": [Interval(Real, 0, MAX_MPE_UM, closed="both")],
        "gross_fraction": [Interval(Real, 0, 1, closed="both")],
        "gross_mm": [Interval(Real, 0, MAX_GROSS_MM, closed="both")],
        "noise_multiplier": [Interval(Real, 0, MAX_NOISE_MULTIPLIER, closed="both")],
    }

    def __post_init__(self) -> None:
        validate(self)
        pos = np.asarray(self.position_mm, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ParameterError(
                type(self).__name__, "position_mm", "3 finite numbers", self.position_mm
            )
        targets = np.asarray(self.targets_mm, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != 3 or targets.shape[0] < 3:
            raise ParameterError(
                type(self).__name__, "targets_mm", "K >= 3 points of 3 coordinates", self.targets_mm
            )
        centred = targets - targets.mean(axis=0)
        if np.linalg.matrix_rank(centred, tol=1e-6) < 2:
            raise ParameterError(
                type(self).__name__, "targets_mm", "points that are not collinear", self.targets_mm
            )
        object.__setattr__(self, "position_mm", tuple(pos.tolist()))
        object.__setattr__(self, "targets_mm", tuple(tuple(t) for t in targets.tolist()))
        nests = np.asarray(() if self.nests_mm is None else self.nests_mm, dtype=float)
        if nests.size:
            if nests.ndim != 2 or nests.shape[1] != 3 or nests.shape[0] < 3:
                raise ParameterError(
                    type(self).__name__,
                    "nests_mm",
                    "empty or K >= 3 points of 3 coordinates",
                    self.nests_mm,
                )
            if not np.all(np.isfinite(nests)):
                raise ParameterError(
                    type(self).__name__, "nests_mm", "finite coordinates", self.nests_mm
                )
            if np.linalg.matrix_rank(nests - nests.mean(axis=0), tol=1e-6) < 2:
                raise ParameterError(
                    type(self).__name__, "nests_mm", "points that are not collinear", self.nests_mm
                )
        object.__setattr__(self, "nests_mm", tuple(tuple(n) for n in nests.reshape(-1, 3).tolist()))
        if self.frame_error is not None:
            frame = np.asarray(self.frame_error, dtype=float)
            if frame.shape != (6,) or not np.all(np.isfinite(frame)):
                raise ParameterError(
                    type(self).__name__,
                    "frame_error",
                    "None or 6 finite numbers [mm, mm, mm, deg, deg, deg]",
                    self.frame_error,
                )
            object.__setattr__(self, "frame_error", tuple(frame.tolist()))

    @property
    def noise_free(self) -> bool:
        """Both MPE terms are 0: the tracker measures exactly."""
        return self.noise_multiplier == 0 or (self.mpe_um == 0 and self.mpe_um_per_m == 0)

    @property
    def targets(self) -> np.ndarray:
        return np.asarray(self.targets_mm)

    def sigma_mm(self, distance_mm: np.ndarray) -> np.ndarray:
        """Per-coordinate standard deviation (mm) of a point at ``distance_mm``:
        ``noise_multiplier x MPE(d) / 2``."""
        mpe_um = self.mpe_um + self.mpe_um_per_m * np.asarray(distance_mm) / 1000.0
        return self.noise_multiplier * mpe_um / 2000.0

    def target_points(self, poses: np.ndarray) -> np.ndarray:
        """World positions (N, K, 3) of the targets for poses (N, 6) [mm, deg]."""
        R = rotation_matrix(poses[:, 3:] * DEG)
        return poses[:, None, :3] + np.einsum("nij,kj->nki", R, self.targets)

    def realize(self, rng: np.random.Generator) -> Self:
        """This tracker with :attr:`frame_error` drawn by simulating the registration.

        The nests ``n_k`` are measured as ``m_k = n_k + sigma(d_k) z_k`` (``z ~ N(0, I3)``,
        ``d_k`` the nest's distance from the tracker) and ``E = fit_rigid(m, n)`` maps the
        measured onto the nominal nests (module doc). Without nests: ``self``.
        """
        if not self.nests_mm:
            return self
        nests = np.asarray(self.nests_mm)
        dist = np.linalg.norm(nests - np.asarray(self.position_mm), axis=1)
        seen = nests + rng.standard_normal(nests.shape) * self.sigma_mm(dist)[:, None]
        return replace(self, frame_error=tuple(fit_rigid(seen, nests[None])[0].tolist()))

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """:data:`FRAME_ERROR_NAMES` when a frame error is drawn (or set), else ``()``."""
        return () if self.frame_error is None else FRAME_ERROR_NAMES

    @property
    def parameters(self) -> np.ndarray:
        """:attr:`frame_error` (6,) [mm, deg], or (0,) without one."""
        return np.asarray(() if self.frame_error is None else self.frame_error, dtype=float)

    def with_parameters(self, values: np.ndarray) -> Self:
        """This tracker with :attr:`parameters` replaced by ``values``."""
        v = np.asarray(values, dtype=float)
        if v.shape != (len(self.parameter_names),):
            raise ValueError(
                f"LaserTracker.with_parameters takes {len(self.parameter_names)} values "
                f"{self.parameter_names}, got shape {v.shape}"
            )
        return self if not v.size else replace(self, frame_error=tuple(v.tolist()))

    def registered_poses(self, poses: np.ndarray) -> np.ndarray:
        """Noise-free reports ``E o P`` (N, 6) [mm, deg] of true poses (N, 6) (module doc)."""
        P, single = as_batch(poses, "poses", POSE_WHAT)
        out = self._registered_poses(P)
        return out[0] if single else out

    def _registered_poses(self, poses: np.ndarray) -> np.ndarray:
        """:meth:`registered_poses` of checked poses (N, 6)."""
        return poses if self.frame_error is None else frame_map(self.frame_error, poses)

    def _frame(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t (3,), R(theta) (3, 3))`` of :attr:`frame_error`."""
        e = np.asarray(self.frame_error)
        return e[:3], rotation_matrix(e[None, 3:] * DEG)[0]

    def measure(self, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Measured poses (N, 6) [mm, deg]: noisy targets, then a batched rigid fit."""
        return self.measure_shots(poses, rng)[0]

    def measure_shots(
        self, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Measured poses (N, 6) [mm, deg] and which shots were gross (N,) bool.

        Targets mapped by :attr:`frame_error`, then the noise, then (drawn after the noise,
        and only if ``gross_fraction > 0``) the gross errors, then the rigid fit.
        """
        points = self.target_points(poses)
        if self.frame_error is not None:
            t, R_E = self._frame()
            points = points @ R_E.T + t
        dist = np.linalg.norm(points - np.asarray(self.position_mm), axis=2)
        noisy = points + rng.standard_normal(points.shape) * self.sigma_mm(dist)[..., None]
        gross = np.zeros(points.shape[0], dtype=bool)
        if self.gross_fraction > 0:
            n, k = points.shape[:2]
            gross = rng.random(n) < self.gross_fraction
            which = rng.integers(k, size=n)
            direction = rng.standard_normal((n, 3))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            rows = np.flatnonzero(gross)
            noisy[rows, which[rows]] += self.gross_mm * direction[rows]
        return fit_rigid(self.targets, noisy), gross

    def pose_covariance(self, poses: np.ndarray) -> np.ndarray:
        """Covariance (N, 6, 6) [mm, deg] of :meth:`measure`'s noise (not the gross errors).

        ``Sigma_P = A diag(sigma^2) A^T`` (:func:`tracker_pose_covariance`) at the reported
        poses :meth:`registered_poses`, where the noise is added.
        """
        P, _ = as_batch(poses, "poses", POSE_WHAT)
        return tracker_pose_covariance(self, self._registered_poses(P))


def fit_rigid(local: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Least-squares pose (N, 6) [mm, deg] mapping ``local`` (K, 3) onto ``world`` (N, K, 3).

    Kabsch: ``H = sum (l - l̄)(w - w̄)^T``, ``R = V diag(1, 1, det(V U^T)) U^T``,
    ``p = w̄ - R l̄``.
    """
    lc = local.mean(axis=0)
    wc = world.mean(axis=1)
    H = np.einsum("ki,nkj->nij", local - lc, world - wc[:, None])
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.matmul(Vt.transpose(0, 2, 1), U.transpose(0, 2, 1))))
    D = np.zeros_like(H)
    D[:, 0, 0] = 1.0
    D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = Vt.transpose(0, 2, 1) @ D @ U.transpose(0, 2, 1)
    p = wc - np.einsum("nij,j->ni", R, lc)
    return np.hstack([p, angles_from_rotation(R) / DEG])


def tracker_pose_jacobian(tracker: LaserTracker, poses: np.ndarray) -> np.ndarray:
    """``A = dP~/dw`` (N, 6, 3K) of the rigid fit w.r.t. the target coordinates, mm/deg per mm.

    ``A = (M^T M)^-1 M^T`` with ``M = dw/dP`` (N, 3K, 6): ``dw_k/dp = I`` and
    ``dw_k/dtheta_j = (dR/dtheta_j) l_k`` (per degree); ``w`` is flattened target-major.
    """
    P, _ = as_batch(poses, "poses", POSE_WHAT)
    return _tracker_pose_jacobian(tracker, P)


def _tracker_pose_jacobian(tracker: LaserTracker, P: np.ndarray) -> np.ndarray:
    """:func:`tracker_pose_jacobian` of checked poses (N, 6)."""
    _, dR = rotation_and_derivatives(P[:, 3:] * DEG)
    targets = tracker.targets
    n, k = P.shape[0], targets.shape[0]
    M = np.empty((n, k, 3, 6))
    M[..., :3] = np.eye(3)
    M[..., 3:] = np.einsum("njab,kb->nkaj", dR, targets) * DEG
    M = M.reshape(n, 3 * k, 6)
    Mt = M.transpose(0, 2, 1)
    return np.linalg.solve(Mt @ M, Mt)


def tracker_pose_covariance(tracker: LaserTracker, poses: np.ndarray) -> np.ndarray:
    """``Sigma_P = A diag(sigma^2) A^T`` (N, 6, 6) of ``tracker.measure`` at ``poses``, mm/deg.

    ``sigma`` = ``tracker.sigma_mm`` at each target's distance from the tracker, the same for
    its three coordinates; ``A`` from :func:`tracker_pose_jacobian`.
    """
    P, _ = as_batch(poses, "poses", POSE_WHAT)
    return _tracker_pose_covariance(tracker, P)


def _tracker_pose_covariance(tracker: LaserTracker, P: np.ndarray) -> np.ndarray:
    """:func:`tracker_pose_covariance` of checked poses (N, 6)."""
    dist = np.linalg.norm(tracker.target_points(P) - np.asarray(tracker.position_mm), axis=2)
    var = np.repeat(tracker.sigma_mm(dist) ** 2, 3, axis=1)  # (N, 3K), target-major
    A = _tracker_pose_jacobian(tracker, P)
    return np.einsum("nik,nk,njk->nij", A, var, A)


def residual_covariance(tracker: LaserTracker, mechanism: object, P: np.ndarray) -> np.ndarray:
    """``Sigma_r = Jq Sigma_P Jq^T`` (N, 6, 6) mm²: the tracker's noise at checked measured
    poses (N, 6) carried into the drive residuals of ``mechanism`` (``Jq = dq/dP``), what a
    weighted identification whitens by (docs/design.md §6)."""
    Jq = mechanism._pose_jacobian(P)  # type: ignore[attr-defined]
    return Jq @ _tracker_pose_covariance(tracker, P) @ Jq.transpose(0, 2, 1)
