"""The paper's intersection (Fig. 1, Table I) and traffic patterns P1-P4 (Table III).

Run ``python -m generators.paper [OUT_DIR]`` to regenerate ``networks/single/`` (the default).

Table III gives, for each direction of travel, arrival rates in vehicles per second for the through,
left-turn and right-turn movements. "N-S" means entering from the north, heading south. P4's
east-west through rates change with time; a rate given "(0-1200 steps)" holds for seconds
[0, 1200) of the 1800-second episode.
"""

from __future__ import annotations

import sys
from pathlib import Path

from generators import layouts
from generators.demand import Flow, write_routes
from generators.netconvert import build_network
from generators.plain_xml import LEFT, RIGHT, STRAIGHT, edge_id, turn

EPISODE_SECONDS = 1800.0

# pattern -> origin approach -> (through, left, right); a through rate may be a tuple of
# (begin s, end s, rate veh/s) segments instead of one number.
Rate = float | tuple[tuple[float, float, float], ...]
TABLE_III: dict[str, dict[str, tuple[Rate, float, float]]] = {
    "P1": {"N": (0.05, 0.025, 0.01), "S": (0.05, 0.025, 0.01),
           "E": (0.1, 0.05, 0.01), "W": (0.1, 0.05, 0.01)},
    "P2": {"N": (0.05, 0.025, 0.01), "S": (0.05, 0.025, 0.01),
           "E": (0.05, 0.1, 0.01), "W": (0.05, 0.1, 0.01)},
    "P3": {"N": (0.1, 0.08, 0.01), "S": (0.05, 0.025, 0.01),
           "E": (0.1, 0.08, 0.01), "W": (0.05, 0.025, 0.01)},
    "P4": {"N": (0.05, 0.025, 0.01), "S": (0.05, 0.025, 0.01),
           "E": (((0.0, 1200.0, 0.05), (1200.0, 1800.0, 0.15)), 0.025, 0.01),
           "W": (((0.0, 600.0, 0.15), (600.0, 1800.0, 0.05)), 0.025, 0.01)},
}  # fmt: skip
PATTERNS = tuple(TABLE_III)


def _segments(rate: Rate) -> tuple[tuple[float, float, float], ...]:
    if isinstance(rate, tuple):
        return rate
    return ((0.0, EPISODE_SECONDS, rate),)


def pattern_flows(pattern: str) -> list[Flow]:
    """The flows of one Table III pattern on the :func:`generators.layouts.single` layout."""
    if pattern not in TABLE_III:
        raise ValueError(f"unknown traffic pattern {pattern!r}; expected one of {list(PATTERNS)}")
    graph = layouts.single()
    flows = []
    for origin, (through, left, right) in TABLE_III[pattern].items():
        exits = {turn(graph, origin, "C", w): w for w in graph.neighbors("C") if w != origin}
        for direction, rate in ((STRAIGHT, through), (LEFT, left), (RIGHT, right)):
            route = (edge_id(origin, "C"), edge_id("C", exits[direction]))
            for k, (begin, end, value) in enumerate(_segments(rate)):
                name = f"{origin}_{direction}" + (f"_{k}" if isinstance(rate, tuple) else "")
                flows.append(Flow(name, route, value, begin, end))
    return flows


def build(out_dir: Path) -> dict[str, Path]:
    """Write ``single.net.xml`` (with its plain XML) and ``P1..P4.rou.xml`` into ``out_dir``."""
    files = {"net": build_network(layouts.single(), out_dir, "single")}
    for pattern in PATTERNS:
        files[pattern] = write_routes(out_dir / f"{pattern}.rou.xml", pattern_flows(pattern))
    return files


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).resolve().parent.parent / "networks" / "single"
    for name, path in build(out).items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
