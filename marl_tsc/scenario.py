"""Scenarios: which network and route files a name stands for, checked before SUMO sees them.

Named scenarios live in the repository's ``networks/`` folder (``$MARL_TSC_NETWORKS`` overrides):

| net             | demands          | files                                                  |
|-----------------|------------------|--------------------------------------------------------|
| ``single``      | ``P1`` .. ``P4`` | ``networks/single/single.net.xml``, ``P{k}.rou.xml``   |
| ``arterialN``   | ``P1`` .. ``P4`` | generated and cached (:mod:`generators.named`)          |
| ``gridRxC``     | ``P1`` .. ``P4`` | generated and cached (:mod:`generators.named`)          |

Any other network is given as a path to its ``.net.xml`` with ``route_files``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from generators import named
from marl_tsc.topology import Network, NetworkFileError

PATTERNS = ("P1", "P2", "P3", "P4")
NAMED_DEMANDS = {"single": PATTERNS}  # shipped in networks/


def networks_dir() -> Path:
    """The folder of shipped scenarios."""
    default = Path(__file__).resolve().parent.parent / "networks"
    return Path(os.environ.get("MARL_TSC_NETWORKS", default))


@dataclass(frozen=True)
class Scenario:
    """A network with its demand.

    Attributes:
        name: short name for reports (``"single/P1"`` or the file stem).
        net_file: the ``.net.xml``.
        route_files: the ``.rou.xml`` files.
    """

    name: str
    net_file: Path
    route_files: tuple[Path, ...]


def is_named(net: str | os.PathLike) -> bool:
    """True for a network given by name (its demands are pattern names), False for a file."""
    return str(net) in NAMED_DEMANDS or named.is_named(str(net))


def resolve(
    net: str | os.PathLike, demand: str | None = None, route_files: tuple | list | None = None
) -> Scenario:
    """Turn ``net`` (a name or a ``.net.xml`` path) and ``demand`` / ``route_files`` into files.

    Raises ValueError for unknown names (listing the valid ones) and FileNotFoundError for
    missing files.
    """
    if not isinstance(net, (str, os.PathLike)):
        raise TypeError(f"net must be a network name or a path, got {type(net).__name__}")
    routes = tuple(Path(p) for p in route_files) if route_files else ()
    if str(net) in NAMED_DEMANDS:
        name = str(net)
        if not routes:
            valid = NAMED_DEMANDS[name]
            if demand not in valid:
                raise ValueError(f"unknown demand {demand!r} for net {name!r}; expected one of {list(valid)}")
            routes = (networks_dir() / name / f"{demand}.rou.xml",)
        scenario = Scenario(f"{name}/{demand}", networks_dir() / name / f"{name}.net.xml", routes)
    elif named.is_named(str(net)):
        name = str(net)
        named.layout(name)  # a malformed name fails here, naming the accepted forms
        if not routes:
            if demand not in PATTERNS:
                raise ValueError(
                    f"unknown demand {demand!r} for net {name!r}; expected one of {list(PATTERNS)}"
                )
            net_file, route_file = named.cached_scenario(name, demand)
            routes = (route_file,)
        else:
            net_file, _ = named.cached_scenario(name, PATTERNS[0])
        scenario = Scenario(f"{name}/{demand}", net_file, routes)
    else:
        path = Path(net)
        if path.suffix != ".xml" and not path.exists():
            raise ValueError(f"unknown net {str(net)!r}; expected {named.ACCEPTED}, or a path to a .net.xml")
        if not routes:
            raise ValueError(f"net {str(net)!r} is a file: give its demand as route_files=[...]")
        scenario = Scenario(path.name.removesuffix(".net.xml"), path, routes)
    for file in (scenario.net_file, *scenario.route_files):
        if not file.is_file():
            raise FileNotFoundError(f"scenario file not found: {file}")
    return scenario


def check_routes(route_file: Path, network: Network) -> None:
    """Raise ValueError when ``route_file`` is not a SUMO route file or names an edge that the
    network lacks (SUMO would otherwise fail deep inside a run)."""
    try:
        root = ET.parse(route_file).getroot()
    except ET.ParseError as err:
        raise NetworkFileError(
            f"{route_file} is not well-formed XML ({err}); expected a SUMO .rou.xml"
        ) from err
    if root.tag != "routes":
        raise NetworkFileError(f"{route_file} has root element <{root.tag}>; expected a SUMO <routes> file")
    for element in root.iter():
        names = (element.get("edges") or "").split()
        names += [
            element.get(k) for k in ("from", "to") if element.get(k) and element.tag in ("trip", "flow")
        ]
        for edge in names:
            if edge not in network.edges:
                raise NetworkFileError(
                    f"{route_file}: {element.tag} {element.get('id')!r} uses edge {edge!r}, "
                    f"which is not in {network.path}"
                )
