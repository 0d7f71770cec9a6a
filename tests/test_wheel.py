"""The built wheel works anywhere: installed in a fresh venv, run from another folder.

The wheel is built from this checkout and installed without dependencies into a new virtual
environment; the dependencies (torch, SUMO, ...) come from this test run's environment through a
path entry, so nothing is downloaded. The import must come from the new venv, not from the source
tree, and the shipped network and presets must come from inside the package.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_wheel_runs_the_paper_intersection_from_another_folder(tmp_path):
    wheels = tmp_path / "wheels"
    build = [
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--no-deps",
        "--no-build-isolation",
        "-q",
        "-w",
        str(wheels),
    ]
    subprocess.run([*build, str(ROOT)], check=True, capture_output=True, timeout=300)
    (wheel,) = wheels.glob("marl_tsc-*.whl")

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    install = [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)]
    subprocess.run(install, check=True, capture_output=True, timeout=300)
    # the dependencies, from this environment; its .pth files (the editable install) are not read
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")

    work = tmp_path / "elsewhere"
    work.mkdir()
    where = subprocess.run(
        [
            str(python),
            "-c",
            "import marl_tsc.presets as p, marl_tsc.scenario as s; "
            "print(p.PRESETS_DIR); print(s.networks_dir()); "
            "print(p.load_preset('city').bases[-1])",  # a chain of presets, inside the wheel
        ],
        cwd=work,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    assert all(Path(w).is_relative_to(site / "marl_tsc" / "data") for w in where), where

    command = [
        str(python),
        "-m",
        "marl_tsc.run",
        "--net",
        "single",
        "--episodes",
        "1",
        "--runs",
        "1",
        "--horizon",
        "60",
        "--workers",
        "1",
        "--no-progress",
        "--out",
        "out",
    ]
    result = subprocess.run(command, cwd=work, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "| dqn |" in result.stdout and (work / "out" / "eval" / "summary.csv").stat().st_size > 0
