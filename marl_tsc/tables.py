"""Small helpers that turn result rows into Markdown tables, so reports are built from data."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table: ``header`` cells, then one line per row (cells formatted with str)."""
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def mean_ci(s: dict[str, float] | None, digits: int = 2) -> str:
    """``mean [low, high]`` of a summary row (keys mean, ci95_low, ci95_high); "-" for None."""
    if s is None:
        return "-"
    return f"{s['mean']:.{digits}f} [{s['ci95_low']:.{digits}f}, {s['ci95_high']:.{digits}f}]"


def summary_table(
    summary: list[dict], controllers: Sequence[str], demands: Sequence[str], metric: str
) -> str:
    """Markdown table: mean [95% CI] of ``metric`` per controller (rows) and demand (columns)."""
    cell = {(s["controller"], s["demand"]): s for s in summary if s["metric"] == metric}
    return markdown_table(
        ["controller", *demands], [[c, *(mean_ci(cell.get((c, d))) for d in demands)] for c in controllers]
    )
