"""Every figure of ppps-bench: a run's own (Figs. 11, 13) and the reports' (Figs. 4, 5, 12, 14).

Agg backend, PNG at ~110 dpi, units on every axis."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ppps_bench.axes import DRIVES, POSE_AXES, POSE_SYMBOLS, POSE_UNITS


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
        ax.set_title(f"{POSE_SYMBOLS[axis]} error")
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


#: the sensitivity terms of :mod:`ppps_bench.sensitivity` as math text (chain index appended)
TERM_SYMBOLS = {
    "dx": r"\delta d_{{x{c}}}",
    "dy": r"\delta d_{{y{c}}}",
    "dz": r"\delta d_{{z{c}}}",
    "lambda_x": r"\delta \lambda_{{x{c}}}",
    "lambda_y": r"\delta \lambda_{{y{c}}}",
    "lambda_z": r"\delta \lambda_{{z{c}}}",
}
#: sensitivities below this (mm or deg per mm) are floating-point round-off, drawn as 0
ROUND_OFF = 1e-12
#: line styles cycled with colours, so overlapping curves stay distinguishable
LINESTYLES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (1, 1)))
#: ε below this (mm; exact predictions, e.g. an oracle) is drawn at this value on the log axis
EPS_FLOOR_MM = 1e-9


def term_label(term: str, chain: str) -> str:
    """Math-text name of a sensitivity term on chain ``chain`` (``1`` or ``i``)."""
    return "$" + TERM_SYMBOLS.get(term, term).format(c=chain) + "$"


def sensitivity_figure(frame: pd.DataFrame, chain: str, title: str, path: str | Path) -> Path:
    """Paper Figs. 4-5: pose error per 1 mm of each term along the pose set, six panels.

    ``frame`` is one ``case`` of :func:`ppps_bench.sensitivity.sensitivity_study`; values
    below :data:`ROUND_OFF` are drawn as 0.
    """
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    terms = list(dict.fromkeys(frame["term"]))
    for k, (ax, axis) in enumerate(zip(axes.ravel(), POSE_AXES, strict=True)):
        for t, term in enumerate(terms):
            rows = frame[frame["term"] == term]
            values = rows[axis].to_numpy()
            ax.plot(
                rows["pose_index"] + 1,
                np.where(np.abs(values) < ROUND_OFF, 0.0, values),
                ls=LINESTYLES[t % len(LINESTYLES)],
                lw=1.4,
                label=term_label(term, chain),
            )
        ax.set_title(f"{POSE_SYMBOLS[axis]} error")
        ax.set_ylabel(f"{POSE_SYMBOLS[axis]} error [{POSE_UNITS[k]} per mm]")
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("pose index (rotation first, then translation)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=11)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, path)


def eps_boxplot_figure(eps: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """Paper Fig. 12: ``|Δd_hat − Δd|`` on the test split, per drive, one box per model (log y).

    ``eps[label]`` is (n_samples, 6) in drive order, pooled over seeds.
    """
    labels = list(eps)
    n = len(labels)
    width = 0.8 / n
    fig, ax = plt.subplots(figsize=(max(8.0, 1.3 * len(DRIVES) * max(n, 2) * 0.45), 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for m, label in enumerate(labels):
        data = np.maximum(np.asarray(eps[label], dtype=float), EPS_FLOOR_MM)
        positions = np.arange(len(DRIVES)) + (m - (n - 1) / 2) * width
        color = colors[m % len(colors)]
        ax.boxplot(
            [data[:, k] for k in range(len(DRIVES))],
            positions=positions,
            widths=width * 0.85,
            patch_artist=True,
            boxprops={"facecolor": color, "alpha": 0.6},
            medianprops={"color": "black"},
            flierprops={"marker": ".", "markersize": 2, "alpha": 0.4},
            manage_ticks=False,
        )
        ax.plot([], [], "s", color=color, alpha=0.6, label=label)
    for boundary in np.arange(len(DRIVES) - 1) + 0.5:
        ax.axvline(boundary, color="0.85", lw=0.8)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(DRIVES)), [f"Δ{d}" for d in DRIVES])
    ax.set_xlabel("drive")
    ax.set_ylabel("ε = |predicted − true drive error| [mm]")
    ax.grid(True, axis="y", which="major", alpha=0.3)
    ax.legend(fontsize=9, ncol=min(n, 5), loc="upper center", bbox_to_anchor=(0.5, -0.13))
    ax.set_title("Drive-error prediction deviation on the test split")
    return _save(fig, path)


def error_bars_figure(stats: Mapping[str, Mapping[str, np.ndarray]], path: str | Path) -> Path:
    """Paper Fig. 14: mean and max |pose error| per axis, bars = median over seeds, whiskers IQR.

    ``stats[series][stat]`` is (n_seeds, 6) for ``stat`` in ``mean``, ``max``; the first series
    is drawn grey (before compensation). Log y; position (mm) and orientation (deg) panels.
    """
    series = list(stats)
    n = len(series)
    width = 0.8 / n
    colors = ["0.55", *plt.rcParams["axes.prop_cycle"].by_key()["color"]]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for r, stat in enumerate(("mean", "max")):
        for c, (cols, unit) in enumerate(((slice(0, 3), "mm"), (slice(3, 6), "deg"))):
            ax = axes[r, c]
            names = POSE_AXES[cols]
            for s, name in enumerate(series):
                values = np.asarray(stats[name][stat], dtype=float)[:, cols]
                q1, med, q3 = np.nanpercentile(values, [25, 50, 75], axis=0)
                x = np.arange(len(names)) + (s - (n - 1) / 2) * width
                ax.bar(
                    x,
                    med,
                    width * 0.9,
                    yerr=np.vstack([med - q1, q3 - med]),
                    color=colors[s % len(colors)],
                    capsize=2,
                    label=name,
                )
            ax.set_yscale("log")
            ax.set_xticks(np.arange(len(names)), [POSE_SYMBOLS[a] for a in names])
            ax.set_ylabel(f"{stat} |error| [{unit}]")
            ax.set_title(f"{stat} {'position' if c == 0 else 'orientation'} error")
            ax.grid(True, axis="y", which="major", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(n, 5), fontsize=10)
    fig.suptitle("Pose error on the verification trajectory: before and after compensation")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, path)
