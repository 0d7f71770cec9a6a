"""The paper's traffic patterns carried over to generated networks.

Every fringe node feeds the network. Its direction of travel is the compass direction of the
road it feeds (a fringe west of the network feeds "W-E" traffic, heading east), and Table III's
rates for that direction apply at the first junction: through, left and right, in vehicles per
second, binomial arrivals. After that first junction a vehicle drives straight on to the fringe
ahead, so each route turns at most once. On an arterial (a 1 x N grid) the E-W road is the major
road of P1; P3's tidal pattern makes traffic from the north and east heavier; P4's east-west
through rates change at 600 s and 1200 s.

| pattern | family                 | see                      |
|---------|------------------------|--------------------------|
| P1      | major / minor road     | Table III, E-W major     |
| P2      | through / left-turn    | Table III, E-W left heavy|
| P3      | tidal                  | Table III, N and E heavy |
| P4      | time-varying           | Table III, E-W through   |
"""

from __future__ import annotations

import itertools

import networkx as nx

from generators.demand import Flow
from generators.layouts import FRINGE
from generators.paper import EPISODE_SECONDS, PATTERNS, TABLE_III
from generators.plain_xml import LEFT, RIGHT, STRAIGHT, edge_id, turn

__all__ = ["PATTERNS", "network_flows"]


def _side(graph: nx.Graph, fringe: str, junction: str) -> str:
    """Compass side of ``fringe`` seen from its junction: where the traffic comes from."""
    dx = graph.nodes[fringe]["x"] - graph.nodes[junction]["x"]
    dy = graph.nodes[fringe]["y"] - graph.nodes[junction]["y"]
    if abs(dx) >= abs(dy):
        return "E" if dx > 0 else "W"
    return "N" if dy > 0 else "S"


def _straight_on(graph: nx.Graph, u: str, v: str) -> list[str]:
    """Nodes driven straight on from the edge u -> v until a fringe node."""
    path = [u, v]
    while graph.nodes[path[-1]]["kind"] != FRINGE:
        ahead = [
            w
            for w in graph.neighbors(path[-1])
            if w != path[-2] and turn(graph, path[-2], path[-1], w) == STRAIGHT
        ]
        if not ahead:
            break
        path.append(ahead[0])
    return path


def network_flows(graph: nx.Graph, pattern: str) -> list[Flow]:
    """Flows of ``pattern`` on any layout; one flow per (fringe entry, turn, rate segment)."""
    if pattern not in TABLE_III:
        raise ValueError(f"unknown traffic pattern {pattern!r}; expected one of {list(PATTERNS)}")
    flows = []
    for fringe in sorted(n for n, d in graph.nodes(data=True) if d["kind"] == FRINGE):
        (junction,) = graph.neighbors(fringe)
        through, left, right = TABLE_III[pattern][_side(graph, fringe, junction)]
        for direction, rate in ((STRAIGHT, through), (LEFT, left), (RIGHT, right)):
            exits = [
                w
                for w in graph.neighbors(junction)
                if w != fringe and turn(graph, fringe, junction, w) == direction
            ]
            if not exits:
                continue
            nodes = [fringe, *_straight_on(graph, junction, exits[0])]
            edges = tuple(edge_id(a, b) for a, b in itertools.pairwise(nodes))
            segments = rate if isinstance(rate, tuple) else ((0.0, EPISODE_SECONDS, rate),)
            for k, (begin, end, value) in enumerate(segments):
                name = f"{fringe}_{direction}" + (f"_{k}" if isinstance(rate, tuple) else "")
                flows.append(Flow(name, edges, value, begin, end))
    return flows
