"""Input checks shared by every public API: shapes, finiteness, and the workspace."""

from __future__ import annotations

import warnings

import numpy as np

POSE_AXES = ("x", "y", "z", "alpha", "beta", "gamma")
POSE_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")
LIMIT_MODES = ("strict", "warn", "off")


class WorkspaceError(ValueError):
    """A pose or drive outside the joint travel or the ball-hinge range (``strict`` mode)."""


class WorkspaceWarning(UserWarning):
    """The same finding as :class:`WorkspaceError`, in ``warn`` mode."""


class KinematicsError(RuntimeError):
    """Forward kinematics did not converge or met a singular Jacobian."""


def as_batch(values: object, name: str, what: str) -> tuple[np.ndarray, bool]:
    """Return ``values`` as a float (N, 6) array and whether a single (6,) row was given.

    ``what`` describes the six columns for the error message. Raises ``ValueError`` on a wrong
    shape, an empty batch or a NaN/inf entry (naming its row and column).
    """
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric with shape (6,) or (N, 6) {what}: {exc}") from exc
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise ValueError(
            f"{name} must have shape (6,) or (N, 6) {what}, got shape {np.shape(values)}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty: need at least one row of shape (6,) {what}")
    bad = ~np.isfinite(arr)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise ValueError(
            f"{name}[{row}, {col}] is {arr[row, col]}: every entry must be finite "
            f"({bad.any(axis=1).sum()} bad row(s))"
        )
    return arr, single


def check_limit_mode(mode: str) -> str:
    if mode not in LIMIT_MODES:
        raise ValueError(f"limit mode must be one of {LIMIT_MODES}, got {mode!r}")
    return mode


def report_violation(mode: str, message: str) -> None:
    """Raise (``strict``) or warn (``warn``) about a workspace violation."""
    if mode == "strict":
        raise WorkspaceError(message)
    if mode == "warn":
        warnings.warn(message, WorkspaceWarning, stacklevel=3)
