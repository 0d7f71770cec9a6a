"""Layout graph -> SUMO plain XML (``.nod.xml``, ``.edg.xml``, ``.con.xml``).

Every road of the layout becomes two SUMO edges, ``"{u}-{v}"`` and ``"{v}-{u}"``. At a signalised
junction every incoming approach has the paper's layout (Fig. 1), lane 0 being the rightmost:

=====  ==========================  ===========================
lane   movements                   leads to (outgoing lane)
=====  ==========================  ===========================
0      through and right turn      through: 0, right: 0
1      through                     through: 1
2      left turn only              left: 2
=====  ==========================  ===========================

Roads with fewer lanes (a layout edge's ``lanes`` attribute) get the layouts of :func:`lane_pairs`.
No U-turns. Turns are classified from geometry (right-hand traffic): the signed angle between the
approach heading and the exit heading.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import networkx as nx

from generators.layouts import FRINGE, TRAFFIC_LIGHT

STRAIGHT, LEFT, RIGHT = "s", "l", "r"


def edge_id(u: str, v: str) -> str:
    """SUMO id of the edge driven from junction ``u`` to junction ``v``."""
    return f"{u}-{v}"


def turn(graph: nx.Graph, u: str, v: str, w: str) -> str | None:
    """Classify driving u -> v -> w as STRAIGHT, LEFT or RIGHT; None for a U-turn."""
    ax, ay = graph.nodes[v]["x"] - graph.nodes[u]["x"], graph.nodes[v]["y"] - graph.nodes[u]["y"]
    bx, by = graph.nodes[w]["x"] - graph.nodes[v]["x"], graph.nodes[w]["y"] - graph.nodes[v]["y"]
    angle = math.degrees(math.atan2(ax * by - ay * bx, ax * bx + ay * by))  # > 0: counter-clockwise
    if abs(angle) <= 30:
        return STRAIGHT
    if abs(angle) >= 150:
        return None
    return LEFT if angle > 0 else RIGHT


# (from lane, to lane) pairs per turn for the paper's 3-lane approach
LANE_PAIRS = {RIGHT: ((0, 0),), STRAIGHT: ((0, 0), (1, 1)), LEFT: ((2, 2),)}


def lane_pairs(direction: str, lanes_in: int, lanes_out: int) -> tuple[tuple[int, int], ...]:
    """(from lane, to lane) pairs of one turn, for an approach of ``lanes_in`` lanes onto a road
    of ``lanes_out`` lanes.

    Three lanes: the paper's layout (:data:`LANE_PAIRS`). Two lanes: lane 0 through and right,
    lane 1 through and left. One lane: every movement from lane 0. Target lanes beyond the exit
    road's lanes fall onto its leftmost lane.
    """
    if lanes_in >= 3:
        pairs = LANE_PAIRS[direction]
    elif lanes_in == 2:
        pairs = {RIGHT: ((0, 0),), STRAIGHT: ((0, 0), (1, 1)), LEFT: ((1, 1),)}[direction]
    else:
        pairs = ((0, 0),)
    return tuple(dict.fromkeys((a, min(b, lanes_out - 1)) for a, b in pairs))


def validate_layout(graph: nx.Graph) -> None:
    """Raise ValueError naming the junction or road when the layout cannot be built."""
    for node, data in graph.nodes(data=True):
        for key in ("x", "y", "kind"):
            if key not in data:
                raise ValueError(f"layout junction {node!r} has no {key!r} attribute")
        if data["kind"] not in (TRAFFIC_LIGHT, FRINGE):
            raise ValueError(
                f"layout junction {node!r} has kind {data['kind']!r}; "
                f"expected {TRAFFIC_LIGHT!r} or {FRINGE!r}"
            )
        if data["kind"] == FRINGE and graph.degree(node) != 1:
            raise ValueError(f"fringe junction {node!r} must have exactly one road")
    for u, v, data in graph.edges(data=True):
        if data.get("length", 1.0) <= 0 or data.get("speed", 1.0) <= 0:
            raise ValueError(f"road {u}-{v} needs length > 0 m and speed > 0 m/s, got {data}")


def _pretty(root: ET.Element) -> bytes:
    ET.indent(root, space="    ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def write_plain_xml(graph: nx.Graph, out_dir: Path, stem: str) -> dict[str, Path]:
    """Write ``{stem}.nod.xml``, ``{stem}.edg.xml`` and ``{stem}.con.xml`` into ``out_dir``.

    Returns the paths by kind (``"nodes"``, ``"edges"``, ``"connections"``). Output is a pure,
    deterministic function of the graph (sorted ids, fixed precision).
    """
    validate_layout(graph)
    out_dir.mkdir(parents=True, exist_ok=True)

    nodes = ET.Element("nodes")
    for node in sorted(graph.nodes):
        data = graph.nodes[node]
        attrs = {"id": node, "x": f"{data['x']:.2f}", "y": f"{data['y']:.2f}"}
        attrs["type"] = "traffic_light" if data["kind"] == TRAFFIC_LIGHT else "priority"
        ET.SubElement(nodes, "node", attrs)

    edges = ET.Element("edges")
    for u, v in sorted(graph.edges):
        data = graph.edges[u, v]
        for a, b in ((u, v), (v, u)):
            attrs = {
                "id": edge_id(a, b),
                "from": a,
                "to": b,
                "numLanes": str(data.get("lanes", 3)),
                "speed": f"{data.get('speed', 13.42):.2f}",
            }
            if "length" in data:
                attrs["length"] = f"{data['length']:.2f}"
            ET.SubElement(edges, "edge", attrs)

    connections = ET.Element("connections")
    for v in sorted(graph.nodes):
        if graph.nodes[v]["kind"] != TRAFFIC_LIGHT:
            continue
        for u in sorted(graph.neighbors(v)):
            for w in sorted(graph.neighbors(v)):
                direction = turn(graph, u, v, w) if w != u else None
                if direction is None:
                    continue
                lanes_in = graph.edges[u, v].get("lanes", 3)
                lanes_out = graph.edges[v, w].get("lanes", 3)
                for from_lane, to_lane in lane_pairs(direction, lanes_in, lanes_out):
                    ET.SubElement(
                        connections,
                        "connection",
                        {
                            "from": edge_id(u, v),
                            "to": edge_id(v, w),
                            "fromLane": str(from_lane),
                            "toLane": str(to_lane),
                        },
                    )

    paths = {
        "nodes": out_dir / f"{stem}.nod.xml",
        "edges": out_dir / f"{stem}.edg.xml",
        "connections": out_dir / f"{stem}.con.xml",
    }
    for key, root in (("nodes", nodes), ("edges", edges), ("connections", connections)):
        paths[key].write_bytes(_pretty(root))
    return paths
