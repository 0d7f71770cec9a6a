"""Demand -> SUMO route files: vehicle types and binomial-arrival flows.

A :class:`Flow` inserts at most one vehicle per simulation second, with probability ``rate``
(SUMO ``<flow probability=...>``): arrivals are binomial, one Bernoulli draw per second, as the
paper specifies (Table III, note a). The draws come from SUMO's own random number generator, so
the SUMO ``--seed`` fixes every arrival.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class VehicleType:
    """A SUMO vType; defaults are the paper's Table I (Krauss car-following model).

    Attributes:
        id: SUMO id of the type.
        length: vehicle length in metres.
        min_gap: gap to the leader when standing, in metres.
        max_speed: in m/s.
        accel: maximum acceleration in m/s^2.
        decel: comfortable deceleration in m/s^2.
        sigma: Krauss driver imperfection in [0, 1]; not given by the paper, SUMO's default 0.5.
    """

    id: str = "car"
    length: float = 5.0
    min_gap: float = 2.5
    max_speed: float = 13.42
    accel: float = 2.6
    decel: float = 4.5
    sigma: float = 0.5

    def attributes(self) -> dict[str, str]:
        return {
            "id": self.id,
            "length": f"{self.length:g}",
            "minGap": f"{self.min_gap:g}",
            "maxSpeed": f"{self.max_speed:g}",
            "accel": f"{self.accel:g}",
            "decel": f"{self.decel:g}",
            "sigma": f"{self.sigma:g}",
            "carFollowModel": "Krauss",
        }


@dataclass(frozen=True)
class Flow:
    """Binomial arrivals along a fixed route.

    Attributes:
        id: SUMO flow id (vehicles are named ``{id}.{k}``).
        edges: the route, as SUMO edge ids from entry to exit.
        rate: probability of one arrival per second (vehicles per second, at most 1).
        begin: first second of the flow (s, inclusive).
        end: end of the flow (s, exclusive).
    """

    id: str
    edges: tuple[str, ...]
    rate: float
    begin: float
    end: float

    def __post_init__(self) -> None:
        if not 0.0 <= self.rate <= 1.0:
            raise ValueError(f"flow {self.id!r}: rate must be in [0, 1] veh/s, got {self.rate}")
        if not self.end > self.begin:
            raise ValueError(f"flow {self.id!r}: end ({self.end}) must be after begin")


def write_routes(path: Path, flows: list[Flow], vtype: VehicleType = VehicleType()) -> Path:
    """Write a route file with one vType and the given flows, sorted by begin time (SUMO needs it).

    Vehicles enter at the speed limit (``departSpeed="max"``) on the best lane for their route
    (``departLane="best"``), so a vehicle is not counted as halting just because it was inserted.
    The file is written to a temporary name and renamed.
    """
    root = ET.Element("routes")
    ET.SubElement(root, "vType", vtype.attributes())
    for flow in sorted(flows, key=lambda f: (f.begin, f.id)):
        element = ET.SubElement(
            root,
            "flow",
            {
                "id": flow.id,
                "type": vtype.id,
                "begin": f"{flow.begin:g}",
                "end": f"{flow.end:g}",
                "probability": f"{flow.rate:g}",
                "departLane": "best",
                "departSpeed": "max",
            },
        )
        ET.SubElement(element, "route", {"edges": " ".join(flow.edges)})
    ET.indent(root, space="    ")
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path
