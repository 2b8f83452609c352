"""Matplotlib figures shared by runs and reports (Agg backend, PNG, units on every axis)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ppps_bench.validation import POSE_AXES, POSE_UNITS

AXIS_LABELS = dict(zip(POSE_AXES, ["x", "y", "z", "α", "β", "γ"], strict=True))


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def trajectory_error_figure(
    before: np.ndarray,
    after: np.ndarray | Mapping[str, np.ndarray],
    label: str,
    path: str | Path,
) -> Path:
    """Paper Fig. 13: |pose error| along the trajectory, before and after, six panels (log y)."""
    afters = {label: after} if isinstance(after, np.ndarray) else dict(after)
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    idx = np.arange(before.shape[0])
    for k, (ax, axis) in enumerate(zip(axes.ravel(), POSE_AXES, strict=True)):
        ax.semilogy(idx, np.abs(before[:, k]) + 1e-12, color="0.4", lw=1.2, label="before")
        for name, arr in afters.items():
            ax.semilogy(idx, np.abs(arr[:, k]) + 1e-12, lw=1.0, label=f"after ({name})")
        ax.set_title(f"{AXIS_LABELS[axis]} error")
        ax.set_ylabel(f"|error| [{POSE_UNITS[k]}]")
        ax.grid(True, which="major", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("trajectory pose index")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Pose error along the verification trajectory")
    fig.tight_layout()  # keeps the y labels of the inner columns clear of their neighbours
    return _save(fig, path)


def convergence_figure(
    curves: Sequence[float] | Mapping[str, np.ndarray], label: str, path: str | Path
) -> Path:
    """Paper Fig. 11: best fitness (MSE, standardized) per iteration; median and IQR if 2-D."""
    series = {label: np.asarray(curves)} if not isinstance(curves, Mapping) else dict(curves)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, arr in series.items():
        arr = np.atleast_2d(np.asarray(arr, dtype=float))
        it = np.arange(1, arr.shape[1] + 1)
        med = np.nanmedian(arr, axis=0)
        ax.semilogy(it, med, label=name if arr.shape[0] == 1 else f"{name} (median)")
        if arr.shape[0] > 1:
            q1, q3 = np.nanpercentile(arr, [25, 75], axis=0)
            ax.fill_between(it, q1, q3, alpha=0.25)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best fitness (MSE, standardized units)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title("Convergence")
    return _save(fig, path)
