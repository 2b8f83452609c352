"""A built wheel carries its configs and runs from any directory (no checkout needed)."""

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_wheel_runs_smoke_from_any_directory(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
         "-w", str(wheels), str(ROOT)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    wheel = next(wheels.glob("ppps_bench-*.whl"))
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    child_site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    # the dependencies come from this environment's site-packages as a plain path entry, so its
    # .pth files (the editable install of this checkout among them) are not executed
    (child_site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(child_site),
         str(wheel)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    elsewhere = tmp_path / "anywhere"
    elsewhere.mkdir()
    where = subprocess.run(
        [str(python), "-c", "import ppps_bench, ppps_bench.conf; print(ppps_bench.conf.__file__)"],
        check=True,
        capture_output=True,
        text=True,
        cwd=elsewhere,
    ).stdout
    assert where.startswith(str(child_site)), where  # the wheel, not this checkout
    proc = subprocess.run(
        [str(python), "-m", "ppps_bench", "+experiment=smoke", "tracking=off"],
        capture_output=True, text=True, cwd=elsewhere, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "mean position error" in proc.stdout
    assert (elsewhere / "outputs").is_dir() and (elsewhere / "data" / "cache").is_dir()
    assert not (child_site / "outputs").exists()
