"""Read a SUMO ``.net.xml`` into frozen dataclasses: signalised junctions, their incoming lanes in a
fixed order, their controlled links (movements) and which links conflict.

Pure Python (xml.etree); no simulator. Input is validated here, before SUMO ever sees it: libsumo
kills the whole Python process with a segmentation fault on some malformed network files.

Incoming lane order (the order of every per-lane observation): a junction's incoming edges
clockwise by the bearing of their upstream end, starting from north (N, E, S, W for the paper
intersection), and within an edge by lane index (0 = rightmost).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from marl_tsc.files import parse_xml

THROUGH, LEFT, RIGHT, UTURN = "through", "left", "right", "uturn"
_TURN_OF_DIR = {"s": THROUGH, "l": LEFT, "L": LEFT, "r": RIGHT, "R": RIGHT, "t": UTURN}


class NetworkFileError(ValueError):
    """A network file is missing, malformed, or not usable; the message names the file."""


@dataclass(frozen=True)
class Link:
    """One controlled connection of a traffic light (one character of its signal state).

    Attributes:
        index: position in the signal state string (SUMO ``linkIndex``).
        from_lane: incoming lane id.
        to_lane: outgoing lane id.
        from_edge: incoming edge id.
        to_edge: outgoing edge id.
        turn: ``"through"``, ``"left"``, ``"right"`` or ``"uturn"``.
        approach: compass label of the incoming edge (``"N"``, ``"E"``, ``"S"``, ``"W"``), from the
            bearing of its upstream end seen from the junction.
    """

    index: int
    from_lane: str
    to_lane: str
    from_edge: str
    to_edge: str
    turn: str
    approach: str


@dataclass(frozen=True)
class SignalJunction:
    """A traffic light and what it controls.

    Attributes:
        id: traffic light id (SUMO ``tlLogic`` id).
        links: controlled links, ordered by ``index``. A program may have signal indices that no
            connection uses (valid SUMO, common in OSM-derived networks): they have no link here,
            the env shows them red, and ``n_links`` counts them.
        incoming_lanes: lanes feeding the controlled links, in the documented order.
        outgoing_lanes: lanes the controlled links lead to, sorted.
        foes: ``foes[i]`` holds the indices of the links that conflict with link ``i`` (from the
            junction's right-of-way requests written by netconvert); one entry per signal index.
        program_states: the signal states of the network's own program for this light, in order.
        program_id: the ``programID`` of that program (the first one in the file).
        program_durations: the duration of each of those phases, seconds.
        n_signals: the length of the program's signal states (None: one per link).
    """

    id: str
    links: tuple[Link, ...]
    incoming_lanes: tuple[str, ...]
    outgoing_lanes: tuple[str, ...]
    foes: tuple[frozenset[int], ...]
    program_states: tuple[str, ...]
    program_id: str = "0"
    program_durations: tuple[float, ...] = ()
    n_signals: int | None = None

    @property
    def n_links(self) -> int:
        """Length of the signal state string: one signal per link index, used or not."""
        return self.n_signals if self.n_signals is not None else len(self.links)

    @cached_property
    def link_at(self) -> dict[int, Link]:
        """Link index -> the controlled link; indices no connection uses are absent."""
        return {link.index: link for link in self.links}


@dataclass(frozen=True)
class Lane:
    """A lane: ``edge`` id, ``index`` (0 = rightmost), ``length`` (m) and ``speed`` limit (m/s)."""

    id: str
    edge: str
    index: int
    length: float
    speed: float


@dataclass(frozen=True)
class Network:
    """The parts of a SUMO network that signal control needs.

    Attributes:
        path: the ``.net.xml`` it was read from.
        junctions: signalised junctions by traffic light id, sorted by id.
        lanes: every non-internal lane by id.
        edges: every non-internal edge id -> (from node, to node).
        nodes: every junction id -> (x, y) position in metres.
        successors: every non-internal edge id -> the edges a vehicle may drive onto from it
            (SUMO's ``<connection>`` elements; a U-turn is there only when the net has one).
    """

    path: Path
    junctions: dict[str, SignalJunction]
    lanes: dict[str, Lane]
    edges: dict[str, tuple[str, str]]
    nodes: dict[str, tuple[float, float]]
    successors: dict[str, frozenset[str]] = field(default_factory=dict)

    @cached_property
    def predecessors(self) -> dict[str, tuple[str, ...]]:
        """Every edge id -> the edges a vehicle may come from onto it (``successors`` inverted),
        sorted."""
        before: dict[str, list[str]] = {}
        for edge, following in self.successors.items():
            for target in following:
                before.setdefault(target, []).append(edge)
        return {edge: tuple(sorted(edges)) for edge, edges in before.items()}

    @cached_property
    def lanes_of_edge(self) -> dict[str, tuple[Lane, ...]]:
        """Every edge id -> its lanes, rightmost first."""
        lanes: dict[str, list[Lane]] = {}
        for lane in self.lanes.values():
            lanes.setdefault(lane.edge, []).append(lane)
        return {edge: tuple(sorted(group, key=lambda lane: lane.index)) for edge, group in lanes.items()}


def _compass(dx: float, dy: float) -> tuple[str, float]:
    bearing = math.degrees(math.atan2(dx, dy)) % 360.0  # clockwise from north
    return "NESW"[int(((bearing + 45.0) % 360.0) // 90.0)], bearing


def _parse(path: Path) -> ET.Element:
    path = Path(path)
    if not path.is_file():
        raise NetworkFileError(f"network file not found: {path}")
    try:
        root = parse_xml(path).getroot()
    except ET.ParseError as err:
        raise NetworkFileError(f"{path} is not well-formed XML ({err}); expected a SUMO .net.xml") from err
    if root.tag != "net":
        raise NetworkFileError(f"{path} has root element <{root.tag}>; expected a SUMO <net> file")
    return root


RAIL_SIGNALS = ("rail_signal", "rail_crossing")  # SUMO junction types that signal trains, not traffic


def read_network(path: Path | str) -> Network:
    """Parse and check a SUMO network; raise :class:`NetworkFileError` naming what is wrong.

    A network without traffic lights is an error: there is nothing to control. Rail signals
    and rail crossings (junction types :data:`RAIL_SIGNALS`; OSM imports have them) are not
    agents: SUMO runs them itself, and their connections name no program.
    """
    path = Path(path)
    root = _parse(path)
    nodes: dict[str, tuple[float, float]] = {}
    requests: dict[str, tuple[list[str], dict[int, str]]] = {}
    rail_signals = set()  # junctions whose connections name them as tl without a program
    for junction in root.iter("junction"):
        if junction.get("type") in RAIL_SIGNALS:
            rail_signals.add(junction.get("id", ""))
        try:
            nodes[junction.get("id", "")] = (float(junction.get("x", "nan")), float(junction.get("y", "nan")))
        except ValueError as err:
            raise NetworkFileError(f"{path}: junction {junction.get('id')!r} has a bad position") from err
        int_lanes = (junction.get("intLanes") or "").split()
        foes = {int(r.get("index", -1)): r.get("foes", "") for r in junction.iter("request")}
        requests[junction.get("id", "")] = (int_lanes, foes)

    lanes: dict[str, Lane] = {}
    edges: dict[str, tuple[str, str]] = {}
    for edge in root.iter("edge"):
        if edge.get("function") == "internal":
            continue
        edge_id = edge.get("id", "")
        edges[edge_id] = (edge.get("from", ""), edge.get("to", ""))
        for lane in edge.iter("lane"):
            try:
                lanes[lane.get("id", "")] = Lane(
                    id=lane.get("id", ""),
                    edge=edge_id,
                    index=int(lane.get("index", "-1")),
                    length=float(lane.get("length", "nan")),
                    speed=float(lane.get("speed", "nan")),
                )
            except ValueError as err:
                raise NetworkFileError(f"{path}: lane {lane.get('id')!r} has a bad attribute") from err

    programs: dict[str, tuple[str, ...]] = {}
    program_ids: dict[str, str] = {}
    durations: dict[str, tuple[float, ...]] = {}
    for logic in root.iter("tlLogic"):
        tls = logic.get("id", "")
        if tls in programs:
            continue
        programs[tls] = tuple(p.get("state", "") for p in logic.iter("phase"))
        program_ids[tls] = logic.get("programID", "0")
        try:
            durations[tls] = tuple(float(p.get("duration", "nan")) for p in logic.iter("phase"))
        except ValueError as err:
            raise NetworkFileError(f"{path}: traffic light {tls!r} has a phase with a bad duration") from err
    if not programs:
        raise NetworkFileError(f"{path} has no traffic lights (<tlLogic>); nothing to control")

    # internal lane -> next internal lane, to follow split internal connections to a request index
    via_next: dict[str, str] = {}
    controlled: dict[str, list[ET.Element]] = {tls: [] for tls in programs}
    successors: dict[str, set[str]] = {edge: set() for edge in edges}
    for conn in root.iter("connection"):
        source = conn.get("from", "")
        if source in successors:
            successors[source].add(conn.get("to", ""))
        if source.startswith(":") and conn.get("via"):
            via_next[f"{source}_{conn.get('fromLane')}"] = conn.get("via", "")
        tls = conn.get("tl")
        if tls is not None and not (tls in rail_signals and tls not in controlled):
            if tls not in controlled:
                raise NetworkFileError(
                    f"{path}: a connection names traffic light {tls!r}, which has no program"
                )
            controlled[tls].append(conn)

    junctions = {}
    for tls in sorted(programs):
        junctions[tls] = _signal_junction(
            path,
            tls,
            controlled[tls],
            programs[tls],
            nodes,
            edges,
            requests,
            via_next,
            program_ids[tls],
            durations[tls],
        )
    follow = {edge: frozenset(to) for edge, to in successors.items()}
    return Network(path=path, junctions=junctions, lanes=lanes, edges=edges, nodes=nodes, successors=follow)


def _signal_junction(
    path: Path,
    tls: str,
    conns: list[ET.Element],
    program: tuple[str, ...],
    nodes: dict[str, tuple[float, float]],
    edges: dict[str, tuple[str, str]],
    requests: dict[str, tuple[list[str], dict[int, str]]],
    via_next: dict[str, str],
    program_id: str = "0",
    program_durations: tuple[float, ...] = (),
) -> SignalJunction:
    if not conns:
        raise NetworkFileError(f"{path}: traffic light {tls!r} controls no connections")
    links: dict[int, Link] = {}
    request_slot: dict[int, tuple[str, int]] = {}  # link index -> (junction id, request index)
    bearings: dict[str, float] = {}
    for conn in conns:
        from_edge, to_edge = conn.get("from", ""), conn.get("to", "")
        if from_edge not in edges or to_edge not in edges:
            raise NetworkFileError(
                f"{path}: traffic light {tls!r} links unknown edge {from_edge!r} -> {to_edge!r}"
            )
        index = int(conn.get("linkIndex", "-1"))
        if index < 0:
            raise NetworkFileError(f"{path}: traffic light {tls!r} has a connection without linkIndex")
        upstream, junction_id = edges[from_edge]
        (ux, uy), (jx, jy) = nodes.get(upstream, (0.0, 0.0)), nodes.get(junction_id, (0.0, 0.0))
        approach, bearings[from_edge] = _compass(ux - jx, uy - jy)
        link = Link(
            index=index,
            from_lane=f"{from_edge}_{conn.get('fromLane')}",
            to_lane=f"{to_edge}_{conn.get('toLane')}",
            from_edge=from_edge,
            to_edge=to_edge,
            turn=_TURN_OF_DIR.get(conn.get("dir", "s"), THROUGH),
            approach=approach,
        )
        links.setdefault(index, link)
        via = conn.get("via")
        int_lanes = requests.get(junction_id, ([], {}))[0]
        while via is not None and via not in int_lanes:
            via = via_next.get(via)
        if via is not None:
            request_slot[index] = (junction_id, int_lanes.index(via))

    # the signal state may have indices no connection uses (valid SUMO, common in OSM-derived
    # networks): those stay red; every link index must fall inside the state
    lengths = sorted({len(state) for state in program})
    if len(lengths) > 1:
        raise NetworkFileError(
            f"{path}: traffic light {tls!r} has a phase state of {lengths[0]} signals for "
            f"{lengths[-1]}: every phase of a program needs one signal per link index"
        )
    n_signals = lengths[0] if lengths else max(links) + 1
    if max(links) >= n_signals:
        raise NetworkFileError(
            f"{path}: traffic light {tls!r} has a connection with linkIndex {max(links)}, but its "
            f"program's states have {n_signals} signals (indices 0..{n_signals - 1})"
        )

    foes: list[set[int]] = [set() for _ in range(n_signals)]
    by_slot = {slot: index for index, slot in request_slot.items()}
    for index, (junction_id, slot) in request_slot.items():
        bits = requests[junction_id][1].get(slot, "")
        for j, bit in enumerate(reversed(bits)):  # the last character is request 0
            other = by_slot.get((junction_id, j))
            if bit == "1" and other is not None:
                foes[index].add(other)
                foes[other].add(index)

    ordered_edges = sorted(bearings, key=lambda e: (bearings[e], e))
    edge_rank = {edge: rank for rank, edge in enumerate(ordered_edges)}
    lane_rank = {
        lk.from_lane: (edge_rank[lk.from_edge], int(lk.from_lane.rsplit("_", 1)[1])) for lk in links.values()
    }
    incoming = tuple(sorted(lane_rank, key=lane_rank.__getitem__))
    outgoing = tuple(sorted({lk.to_lane for lk in links.values()}))
    return SignalJunction(
        id=tls,
        links=tuple(links[i] for i in sorted(links)),
        incoming_lanes=incoming,
        outgoing_lanes=outgoing,
        foes=tuple(frozenset(f) for f in foes),
        program_states=program,
        program_id=program_id,
        program_durations=program_durations,
        n_signals=n_signals,
    )
