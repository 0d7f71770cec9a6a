"""Read arrival rates out of SUMO route files: vehicles per second on each controlled link.

Used by the fixed-time controller, which pre-calculates green splits from the demand (paper IV-D).
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

from marl_tsc.files import parse_xml
from marl_tsc.topology import Network


def _rate(flow: ET.Element, begin: float, end: float) -> float:
    """Vehicles per second of a ``<flow>`` while it runs."""
    if flow.get("probability") is not None:
        return float(flow.get("probability"))
    if flow.get("vehsPerHour") is not None:
        return float(flow.get("vehsPerHour")) / 3600.0
    if flow.get("perHour") is not None:
        return float(flow.get("perHour")) / 3600.0
    if flow.get("period") is not None:
        return 1.0 / float(flow.get("period"))
    if flow.get("number") is not None:
        return float(flow.get("number")) / max(end - begin, 1e-9)
    return 0.0


def link_rates(
    network: Network, route_files: tuple[Path, ...], horizon: float, start: float = 0.0
) -> dict[tuple[str, int], float]:
    """Mean arrival rate (veh/s over [start, horizon), seconds) on every controlled link.

    A vehicle of a movement with several lanes (the two through lanes) is split evenly over
    them. Returns {(traffic light id, link index): rate}.
    """
    routes: dict[str, list[str]] = {}
    demand: dict[tuple[str, ...], float] = defaultdict(float)  # route edges -> mean veh/s
    for path in route_files:
        root = parse_xml(path).getroot()
        for route in root.iter("route"):
            if route.get("id"):
                routes[route.get("id")] = route.get("edges", "").split()
        for element in root:
            if element.tag not in ("flow", "vehicle", "trip"):
                continue
            child = element.find("route")
            if child is not None:
                edges = child.get("edges", "").split()
            elif element.get("route") in routes:
                edges = routes[element.get("route")]
            else:
                edges = [e for e in (element.get("from"), element.get("to")) if e]
            span = horizon - start
            if element.tag == "flow":
                begin = float(element.get("begin", 0))
                end = float(element.get("end", horizon))
                overlap = max(0.0, min(end, horizon) - max(begin, start))
                demand[tuple(edges)] += _rate(element, begin, end) * overlap / span
            elif start <= float(element.get("depart", 0)) < horizon:
                demand[tuple(edges)] += 1.0 / span

    movement_links: dict[tuple[str, str], list[tuple[str, int]]] = defaultdict(list)
    for tls, junction in network.junctions.items():
        for link in junction.links:
            movement_links[(link.from_edge, link.to_edge)].append((tls, link.index))
    rates: dict[tuple[str, int], float] = {
        (tls, link.index): 0.0 for tls, j in network.junctions.items() for link in j.links
    }
    for edges, rate in demand.items():
        for movement in itertools.pairwise(edges):
            links = movement_links.get(movement, [])
            for key in links:
                rates[key] += rate / len(links)
    return rates


def demand_changes(route_files: tuple[Path, ...], horizon: float) -> list[float]:
    """The times (s) inside (0, horizon) at which some ``<flow>`` begins or ends: where the
    arrival rates change (P4's peak: 600 and 1200)."""
    times = set()
    for path in route_files:
        for flow in parse_xml(path).getroot().iter("flow"):
            times |= {float(flow.get(k)) for k in ("begin", "end") if flow.get(k) is not None}
    return sorted(t for t in times if 0 < t < horizon)
