"""The simulated cell in one import: error distributions, tracker, compliance, datasets, scores.

``make_cell(preset, seed)`` builds a real mechanism (presets ``paper``, ``none``, ``tracker``,
``compliant``); ``build_dataset`` measures it as a laser tracker would; ``score_compensation``
scores any model with ``predict(poses) -> Δd_hat`` on a trajectory (DESIGN.md §5-6).
"""

from ppps_bench.cell import PRESETS, Cell, CellSpec, make_cell, preset
from ppps_bench.compliance import ColumnCompliance
from ppps_bench.datasets import Dataset, DatasetSpec, DatasetWarning, build_dataset
from ppps_bench.error_distributions import BlockDistribution, ErrorDistribution
from ppps_bench.models.reference import NoCompensation, Oracle
from ppps_bench.scoring import Score, evaluate_compensation, pose_error, score_compensation
from ppps_bench.tracker import LaserTracker

__all__ = [
    "PRESETS",
    "BlockDistribution",
    "Cell",
    "CellSpec",
    "ColumnCompliance",
    "Dataset",
    "DatasetSpec",
    "DatasetWarning",
    "ErrorDistribution",
    "LaserTracker",
    "NoCompensation",
    "Oracle",
    "Score",
    "build_dataset",
    "evaluate_compensation",
    "make_cell",
    "pose_error",
    "preset",
    "score_compensation",
]
