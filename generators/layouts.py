"""Junction graphs: which junctions exist, where they are, and which are joined by a road.

A layout is an undirected :class:`networkx.Graph`. Node attributes:

- ``x``, ``y``: position in metres;
- ``kind``: ``"traffic_light"`` for a signalised junction, ``"fringe"`` for a dead end where traffic
  enters and leaves the network.

Every graph edge is a two-way road. Edge attributes (all optional, defaults from :class:`RoadSpec`):
``lanes`` (lanes per direction), ``speed`` (m/s), ``length`` (m, the length SUMO reports for every
lane of the road).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx

TRAFFIC_LIGHT = "traffic_light"
FRINGE = "fringe"


@dataclass(frozen=True)
class RoadSpec:
    """Road defaults shared by every generated network (Table I of the paper).

    Attributes:
        length: lane length in metres between junction and neighbour (150 m in the paper).
        speed: speed limit in m/s (13.42 m/s = 30 mph in the paper).
        lanes: lanes per direction (3: through + right, through, left only).
    """

    length: float = 150.0
    speed: float = 13.42
    lanes: int = 3

    def __post_init__(self) -> None:
        if not self.length > 0:
            raise ValueError(f"road length must be > 0 metres, got {self.length!r}")
        if not self.speed > 0:
            raise ValueError(f"road speed must be > 0 m/s, got {self.speed!r}")
        if self.lanes != 3:
            raise ValueError(
                f"the paper's approach layout needs 3 lanes per direction, got lanes={self.lanes!r}"
            )


DEFAULT_ROAD = RoadSpec()


def _add_junction(graph: nx.Graph, name: str, x: float, y: float, kind: str) -> None:
    graph.add_node(name, x=float(x), y=float(y), kind=kind)


def single(road: RoadSpec = DEFAULT_ROAD) -> nx.Graph:
    """The paper's intersection (Fig. 1): junction ``C`` with four arms to fringe nodes N, E, S, W."""
    graph = nx.Graph(name="single")
    _add_junction(graph, "C", 0, 0, TRAFFIC_LIGHT)
    arms = {"N": (0, 1), "E": (1, 0), "S": (0, -1), "W": (-1, 0)}
    for name, (dx, dy) in arms.items():
        _add_junction(graph, name, dx * road.length, dy * road.length, FRINGE)
        graph.add_edge("C", name, lanes=road.lanes, speed=road.speed, length=road.length)
    return graph


def grid(rows: int, cols: int, road: RoadSpec = DEFAULT_ROAD) -> nx.Graph:
    """``rows`` x ``cols`` signalised junctions ``J{r}_{c}`` (row 0 at the north), one fringe node per
    boundary arm. Rows run east-west, columns north-south; spacing is ``road.length``."""
    if rows < 1 or cols < 1:
        raise ValueError(f"a grid needs at least 1 row and 1 column, got {rows}x{cols}")
    graph = nx.Graph(name=f"grid{rows}x{cols}")
    step = road.length
    for r in range(rows):
        for c in range(cols):
            _add_junction(graph, f"J{r}_{c}", c * step, -r * step, TRAFFIC_LIGHT)
    attrs = {"lanes": road.lanes, "speed": road.speed, "length": road.length}
    for r in range(rows):
        for c in range(cols):
            here = f"J{r}_{c}"
            if c + 1 < cols:
                graph.add_edge(here, f"J{r}_{c + 1}", **attrs)
            if r + 1 < rows:
                graph.add_edge(here, f"J{r + 1}_{c}", **attrs)
    for r in range(rows):
        _add_junction(graph, f"W{r}", -step, -r * step, FRINGE)
        _add_junction(graph, f"E{r}", cols * step, -r * step, FRINGE)
        graph.add_edge(f"W{r}", f"J{r}_0", **attrs)
        graph.add_edge(f"J{r}_{cols - 1}", f"E{r}", **attrs)
    for c in range(cols):
        _add_junction(graph, f"N{c}", c * step, step, FRINGE)
        _add_junction(graph, f"S{c}", c * step, -rows * step, FRINGE)
        graph.add_edge(f"N{c}", f"J0_{c}", **attrs)
        graph.add_edge(f"J{rows - 1}_{c}", f"S{c}", **attrs)
    return graph


def arterial(n: int, road: RoadSpec = DEFAULT_ROAD) -> nx.Graph:
    """A corridor of ``n`` signalised junctions along an east-west major road: a 1 x n grid."""
    if n < 1:
        raise ValueError(f"an arterial needs at least 1 junction, got {n}")
    graph = grid(1, n, road)
    graph.graph["name"] = f"arterial{n}"
    return graph


def mixed(road: RoadSpec = DEFAULT_ROAD) -> nx.Graph:
    """A heterogeneous corridor of three signalised junctions, for mixed action and observation
    sizes under one shared network.

    ``J0_0`` has the paper's four 3-lane arms; ``J0_1`` is a T-junction (no south arm);
    ``J0_2`` has four arms, its north arm a two-lane road (2 lanes per direction).
    """
    graph = arterial(3, road)
    graph.graph["name"] = "mixed"
    graph.remove_node("S1")
    graph.edges["N2", "J0_2"]["lanes"] = 2
    return graph
