"""Verification trajectories: the paper's Eq. 20, a feasible variant, and CSV files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ppps_bench import paper
from ppps_bench.validation import POSE_AXES, as_batch, check_limit_mode


def quintic(tau: np.ndarray) -> np.ndarray:
    """Rest-to-rest quintic ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, tau clamped to [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t**2)


def paper_eq20(
    n: int = 600,
    home_z: float = 1055.0,
    translation_mm: tuple[float, float, float] = paper.EQ20_TRANSLATION_MM,
    rotation_deg: tuple[float, float, float] = paper.EQ20_ROTATION_DEG,
) -> np.ndarray:
    """Eq. 20 sampled at ``n`` instants on [0, T2]: poses (n, 6) [mm, deg].

    The angles reach ``rotation_deg`` at T1 = 47.1866 s and hold; the translations reach
    ``translation_mm`` at T2 = 129.6866 s; z is ``home_z`` plus its component.
    """
    if not isinstance(n, int | np.integer) or n < 2:
        raise ValueError(f"trajectory length n must be an integer >= 2, got {n!r}")
    t = np.linspace(0.0, paper.EQ20_TRANSLATION_T, n)
    s_rot = quintic(t / paper.EQ20_ROTATION_T)[:, None]
    s_tra = quintic(t / paper.EQ20_TRANSLATION_T)[:, None]
    poses = np.hstack([s_tra * np.asarray(translation_mm), s_rot * np.asarray(rotation_deg)])
    poses[:, 2] += home_z
    return poses


def paper_eq20_feasible(mechanism: object, n: int = 600, fraction: float = 0.95) -> np.ndarray:
    """Eq. 20 with its translation scaled uniformly so every joint stays within ``fraction``
    of its travel (bisection on the scale; rotations unchanged). Same shape, same timing."""
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction of travel must be in (0, 1], got {fraction}")
    mech = mechanism
    home_z = mech.geometry.H  # type: ignore[attr-defined]
    travel = np.tile(mech.limits.travel, 4)  # type: ignore[attr-defined]

    def peak(scale: float) -> float:
        tr = tuple(scale * np.asarray(paper.EQ20_TRANSLATION_MM))
        q = mech.joint_readings(paper_eq20(n, home_z, tr), limits="off")  # type: ignore[attr-defined]
        return float(np.max(np.abs(q) / travel))

    lo, hi = 0.0, 1.0
    if peak(hi) <= fraction:
        lo = hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(mid) <= fraction else (lo, mid)
    return paper_eq20(n, home_z, tuple(lo * np.asarray(paper.EQ20_TRANSLATION_MM)))


def load_csv(path: str | Path) -> np.ndarray:
    """A user trajectory: CSV with header ``x,y,z,alpha,beta,gamma`` (mm, deg), one pose a row."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory CSV not found: {path}")
    with path.open() as fh:
        header = [h.strip() for h in fh.readline().strip().split(",")]
    if tuple(header) != POSE_AXES:
        raise ValueError(f"{path}: header must be {','.join(POSE_AXES)}, got {','.join(header)}")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    poses, _ = as_batch(data, f"trajectory {path.name}", "[x, y, z mm, alpha, beta, gamma deg]")
    return poses


def save_csv(path: str | Path, poses: np.ndarray) -> None:
    """Write poses (N, 6) [mm, deg] in the format :func:`load_csv` reads."""
    P, _ = as_batch(poses, "poses", "[x, y, z mm, alpha, beta, gamma deg]")
    np.savetxt(path, P, delimiter=",", header=",".join(POSE_AXES), comments="", fmt="%.10g")


TRAJECTORY_KINDS = ("paper_eq20", "paper_eq20_feasible", "csv")


@dataclass(frozen=True)
class TrajectorySpec:
    """A verification trajectory as config: ``kind`` (``paper_eq20``, ``paper_eq20_feasible``
    or ``csv`` with ``path``), its length ``n`` and the limit-check ``limits`` mode used when
    it is commanded (Eq. 20 exceeds Table 1's travel, so it runs in ``warn`` mode)."""

    kind: str = "paper_eq20"
    n: int = 600
    path: str | None = None
    fraction: float = 0.95
    limits: str = "warn"

    def __post_init__(self) -> None:
        if self.kind not in TRAJECTORY_KINDS:
            raise ValueError(
                f"trajectory.kind must be one of {TRAJECTORY_KINDS}, got {self.kind!r}"
            )
        if self.kind == "csv" and not self.path:
            raise ValueError("trajectory.path is required when trajectory.kind is 'csv'")
        if self.kind == "csv" and not Path(self.path).is_file():  # type: ignore[arg-type]
            raise ValueError(f"trajectory.path: no such CSV file {self.path}")
        if not isinstance(self.n, int) or self.n < 2:
            raise ValueError(f"trajectory.n must be an integer >= 2, got {self.n!r}")
        check_limit_mode(self.limits)

    def poses(self, mechanism: object) -> np.ndarray:
        """The trajectory (n, 6) [mm, deg] for ``mechanism`` (its home height and travel)."""
        if self.kind == "csv":
            return load_csv(self.path)  # type: ignore[arg-type]
        if self.kind == "paper_eq20_feasible":
            return paper_eq20_feasible(mechanism, self.n, self.fraction)
        return paper_eq20(self.n, mechanism.geometry.H)  # type: ignore[attr-defined]
