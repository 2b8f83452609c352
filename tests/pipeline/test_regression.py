"""The metrics of fixed configs and seeds are pinned bit for bit (values from before the layout
change, commit f812d95): a refactoring that moves code must not move a number."""

import warnings

import pytest

from ppps_bench.config import compose
from ppps_bench.pipeline.experiment import run_config

#: (overrides, {metric: float.hex}) measured on the code before the move
PINNED = {
    "rbf paper seed 0": (
        ["+experiment=rbf"],
        {
            "before/mean_position_error_mm": "0x1.3a79b41d795e5p-3",
            "after/mean_position_error_mm": "0x1.206062e9c7d20p-6",
            "improvement/mean_pose_pct": "0x1.4dc385575a6cdp+6",
            "after/max_abs_gamma": "0x1.a239b42d65a4ep-12",
            "prediction/eps_mean_dx1": "0x1.598a8194f4af3p-9",
            "prediction/eps_exact_max_dz3": "0x1.76145e6536698p-8",
        },
    ),
    "rbf tracker seed 1": (
        ["+experiment=rbf", "cell=tracker", "seed=1"],
        {
            "before/mean_position_error_mm": "0x1.f8dcdec63db9dp-4",
            "after/mean_position_error_mm": "0x1.7164573bcd3fap-7",
            "improvement/mean_pose_pct": "0x1.2f5cd615df879p+6",
            "prediction/eps_mean_dx1": "0x1.1f9d6f17c8871p-6",
        },
    ),
    "kinematic_calibration tracker seed 1": (
        ["+experiment=kinematic_calibration", "cell=tracker", "seed=1"],
        {
            "before/mean_position_error_mm": "0x1.f8dcdec63db9dp-4",
            "after/mean_position_error_mm": "0x1.bb31457d8014fp-9",
            "improvement/mean_pose_pct": "0x1.789d5239b568fp+6",
            "after/max_abs_gamma": "0x1.e705325c96424p-15",
            "prediction/eps_mean_dx1": "0x1.1762e9e6690a4p-6",
        },
    ),
}


@pytest.mark.parametrize("case", list(PINNED))
def test_metrics_are_bit_identical(case, tmp_path):
    overrides, expected = PINNED[case]
    cfg = compose([f"paths.root_dir={tmp_path}", "tracking=off", *overrides])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        metrics = run_config(cfg).score.metrics
    got = {key: float(metrics[key]).hex() for key in expected}
    assert got == expected


def test_kinematic_calibration_on_the_paper_cell_is_exact(tmp_path):
    """Without noise the identification is exact: only Newton round-off is left (< 1e-9 mm)."""
    overrides = ["tracking=off", "+experiment=kinematic_calibration"]
    cfg = compose([f"paths.root_dir={tmp_path}", *overrides])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        metrics = run_config(cfg).score.metrics
    assert float(metrics["before/mean_position_error_mm"]).hex() == "0x1.3a79b41d795e5p-3"
    assert metrics["after/mean_position_error_mm"] < 1e-9
