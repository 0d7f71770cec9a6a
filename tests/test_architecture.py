"""The layers contract of pyproject.toml names every module, and import-linter keeps it.

import-linter's layers contract only checks the modules it names; this test makes sure a new
module cannot slip in unnamed (docs/architecture.md draws the layers)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from marl_tsc.files import read_toml

ROOT = Path(__file__).resolve().parent.parent


def _layered() -> set[str]:
    contracts = read_toml(ROOT / "pyproject.toml")["tool"]["importlinter"]["contracts"]
    (layers,) = [c["layers"] for c in contracts if c["type"] == "layers"]
    return {name.strip() for layer in layers for name in layer.split("|")}


def test_every_module_is_in_a_layer():
    modules = {f"marl_tsc.{p.stem}" for p in (ROOT / "marl_tsc").glob("*.py") if p.stem != "__init__"}
    modules |= {f"marl_tsc.{p.parent.name}" for p in (ROOT / "marl_tsc").glob("*/__init__.py")}
    assert modules - _layered() == set(), "add these modules to a layer in pyproject.toml"
    assert _layered() - modules - {"generators"} == set(), "the layers name modules that do not exist"


@pytest.mark.skipif(
    shutil.which("lint-imports", path=str(Path(sys.executable).parent)) is None,
    reason="import-linter is not installed (the dev extra)",
)
def test_import_linter_keeps_the_contracts():
    lint = Path(sys.executable).parent / "lint-imports"
    result = subprocess.run([str(lint)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-3000:]
    assert "3 kept, 0 broken" in result.stdout


UPPER_HALF_LINES = 450


def test_every_module_of_the_upper_half_of_the_layers_stays_under_450_lines():
    """The brief: small modules with one job each; a module of the upper half of the layers
    (command lines down to the algorithm) stays under 450 lines, a package's files each."""
    contracts = read_toml(ROOT / "pyproject.toml")["tool"]["importlinter"]["contracts"]
    (layers,) = [c["layers"] for c in contracts if c["type"] == "layers"]
    # the upper half, the middle layer of an odd count included
    upper = [name.strip() for layer in layers[: (len(layers) + 1) // 2] for name in layer.split("|")]
    files = []
    for name in upper:
        path = ROOT / Path(*name.split("."))
        files += sorted(path.glob("*.py")) if path.is_dir() else [path.with_suffix(".py")]
    assert len(files) > 20  # the upper half holds most of marl_tsc
    long = {
        str(f.relative_to(ROOT)): n
        for f in files
        if (n := len(f.read_text().splitlines())) >= UPPER_HALF_LINES
    }
    assert long == {}, f"split these by job: {long}"
