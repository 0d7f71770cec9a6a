"""The experiment scripts run end to end in tiny configurations (they are benchmarks, not tests:
only that they run and write their tables is checked here)."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT


def _run(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_speed_benchmark_runs_tiny(tmp_path):
    stdout = _run(
        "experiments/speed.py",
        "--nets",
        "single",
        "grid2x2",
        "--horizon",
        "60",
        "--repeats",
        "1",
        "--out",
        str(tmp_path),
    )
    assert "| single | 1 |" in stdout and "| grid2x2 | 4 |" in stdout
    assert (tmp_path / "speed.csv").exists()


def test_ablation_runs_tiny(tmp_path):
    stdout = _run(
        "experiments/ablation.py",
        "--out",
        str(tmp_path),
        "--episodes",
        "1",
        "--seeds",
        "0",
        "--runs",
        "1",
        "--horizon",
        "60",
        "--workers",
        "1",
        "--variant",
        "paper:",
        "--variant",
        "adam: optimizer=adam learning_rate=0.001",
    )
    assert "| paper |" in stdout and "| adam |" in stdout
    assert (tmp_path / "ablation.md").exists()
