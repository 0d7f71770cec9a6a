"""Every command in the docs' `bash quick` and `python quick` blocks runs as written."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```(bash|python) quick\n(.*?)^```", re.S | re.M)


def quick_blocks() -> list[tuple[str, str, str]]:
    found = []
    for page in DOCS:
        for k, match in enumerate(BLOCK.finditer(page.read_text(encoding="utf-8"))):
            found.append((f"{page.relative_to(ROOT)}#{k}", match.group(1), match.group(2)))
    return found


def test_the_docs_have_quick_blocks():
    assert len(quick_blocks()) >= 5


@pytest.mark.parametrize(
    ("where", "kind", "code"),
    # one page's blocks run in order on one worker (`--dist loadgroup`): a later block may use an
    # earlier one's output, as getting-started's `watch` uses the model its `run` trained
    [
        pytest.param(*block, id=block[0], marks=pytest.mark.xdist_group(block[0].split("#")[0]))
        for block in quick_blocks()
    ],
)
def test_quick_block_runs(where, kind, code):
    if kind == "python":
        command = [sys.executable, "-c", code]
    else:
        text = code.replace("\\\n", " ").strip()
        assert "\n" not in text, f"{where}: one command per quick block"
        command = shlex.split(text)
        assert command[0] == ".venv/bin/python", f"{where}: quick commands start with .venv/bin/python"
        command[0] = sys.executable
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"{where} failed:\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}"
