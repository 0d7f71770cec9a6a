"""Named networks: ``single``, ``mixed``, ``arterialN``, ``gridRxC``, with their demand patterns P1-P4.

    python -m generators.named grid3x3 --out networks/grid3x3     # write files for netedit

Generated files are cached by a hash of their inputs and the SUMO version
(:func:`generators.netconvert.cached_network`), so a name costs one netconvert run per machine.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import networkx as nx

from generators import layouts
from generators.demand import write_routes
from generators.netconvert import build_network, cached_network
from generators.network_demand import PATTERNS, network_flows

ACCEPTED = (
    "single, mixed (a T-junction and a two-lane road), arterialN (N >= 1, e.g. arterial5) "
    "or gridRxC (R, C >= 1, e.g. grid3x3)"
)
_GRID = re.compile(r"grid(\d+)x(\d+)")
_ARTERIAL = re.compile(r"arterial(\d+)")


def is_named(name: str) -> bool:
    """True when ``name`` looks like a generated network name (valid or not)."""
    return isinstance(name, str) and (name in ("single", "mixed") or name.startswith(("grid", "arterial")))


def layout(name: str, road: layouts.RoadSpec = layouts.DEFAULT_ROAD) -> nx.Graph:
    """The layout graph of a named network; ValueError listing the accepted forms otherwise."""
    if name == "single":
        return layouts.single(road)
    if name == "mixed":
        return layouts.mixed(road)
    if match := _GRID.fullmatch(name):
        rows, cols = int(match.group(1)), int(match.group(2))
        if rows >= 1 and cols >= 1:
            return layouts.grid(rows, cols, road)
    if match := _ARTERIAL.fullmatch(name):
        n = int(match.group(1))
        if n >= 1:
            return layouts.arterial(n, road)
    raise ValueError(f"malformed network name {name!r}; accepted forms: {ACCEPTED}")


def cached_scenario(
    name: str, pattern: str, road: layouts.RoadSpec = layouts.DEFAULT_ROAD
) -> tuple[Path, Path]:
    """(net file, route file) of a named network and demand pattern, built once and cached."""
    graph = layout(name, road)
    net = cached_network(graph, name)
    routes = net.parent / f"{pattern}.rou.xml"
    if not routes.exists():
        write_routes(routes, network_flows(graph, pattern))
    return net, routes


def write_out(name: str, out_dir: Path, road: layouts.RoadSpec = layouts.DEFAULT_ROAD) -> dict[str, Path]:
    """Write the plain XML, the ``.net.xml`` and every pattern's routes into ``out_dir``."""
    graph = layout(name, road)
    files = {"net": build_network(graph, out_dir, name)}
    for pattern in PATTERNS:
        files[pattern] = write_routes(out_dir / f"{pattern}.rou.xml", network_flows(graph, pattern))
    return files


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m generators.named",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", help=ACCEPTED)
    parser.add_argument("--out", type=Path, required=True, help="folder for the files")
    parser.add_argument("--length", type=float, default=150.0, help="link length, m")
    parser.add_argument("--speed", type=float, default=13.42, help="speed limit, m/s")
    args = parser.parse_args(argv)
    for kind, path in write_out(args.name, args.out, layouts.RoadSpec(args.length, args.speed)).items():
        print(f"{kind}: {path}")


if __name__ == "__main__":
    main()
