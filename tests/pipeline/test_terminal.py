"""What the CLI prints: the sweep summary's columns and the one-line warnings."""

import io
import warnings

from rich.console import Console

from ppps_bench.kinematics.workspace import WorkspaceWarning
from ppps_bench.pipeline.terminal import metrics_text, one_line_warnings, summary_table


def rendered(table) -> str:
    out = Console(file=io.StringIO(), width=200)
    out.print(table)
    return out.file.getvalue()


def test_a_measured_sweep_is_summarized_by_its_cross_validated_scores():
    rows = [
        {"label": name, "ok": True, "metrics": {"validation/rmse_drive_mm": v, "fit_seconds": 1.0}}
        for name, v in (("woa_rbf", 0.02), ("linear", 0.003))
    ]
    table = summary_table(rows, "seeds", None)
    headers = [c.header for c in table.columns]
    assert headers[2] == "CV drive RMS [mm]" and "pos. err. after [mm]" not in headers
    text = rendered(table)
    assert text.index("linear") < text.index("woa_rbf")  # ranked by the CV RMS
    assert metrics_text(rows[1]["metrics"]).startswith("CV drive RMS [mm] 0.003")


def test_a_simulated_sweep_is_summarized_by_the_error_after():
    rows = [
        {"label": "rbf", "ok": True, "metrics": {"after/mean_position_error_mm": 0.01}},
        {"label": "none", "ok": True, "metrics": {"after/mean_position_error_mm": 0.15}},
    ]
    table = summary_table(rows, "seeds", None)
    headers = [c.header for c in table.columns]
    assert headers[2] == "pos. err. after [mm]" and "CV drive RMS [mm]" not in headers
    text = rendered(table)
    assert text.index("rbf") < text.index("none")


def test_library_warnings_show_once_per_kind_and_ours_every_time(capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        one_line_warnings()
        for dim in range(6):  # scikit-learn's GP: one warning per kernel dimension
            message = f"dimension {dim} of parameter length_scale is close to 0.01"
            warnings.warn(message, UserWarning, stacklevel=1)
        warnings.warn("another library message", UserWarning, stacklevel=1)
        for _ in range(2):
            warnings.warn("pose index 4 is outside the workspace", WorkspaceWarning, stacklevel=1)
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "warning (UserWarning): dimension 0 of parameter length_scale is close to 0.01 "
        "(shown once)",
        "warning (UserWarning): another library message (shown once)",
        "warning (WorkspaceWarning): pose index 4 is outside the workspace",
        "warning (WorkspaceWarning): pose index 4 is outside the workspace",
    ]
