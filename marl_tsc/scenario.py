"""Scenarios: which network and route files a name stands for, checked before SUMO sees them.

Named scenarios live in the repository's ``networks/`` folder (in an installed wheel
``marl_tsc/data/networks/``; ``$MARL_TSC_NETWORKS`` overrides):

| net             | demands          | files                                                  |
|-----------------|------------------|--------------------------------------------------------|
| ``single``      | ``P1`` .. ``P4`` | ``networks/single/single.net.xml``, ``P{k}.rou.xml``   |
| ``arterialN``   | ``P1`` .. ``P4`` | generated and cached (:mod:`generators.named`)          |
| ``gridRxC``     | ``P1`` .. ``P4`` | generated and cached (:mod:`generators.named`)          |

Any other network is given as a path: a SUMO configuration ``.sumocfg`` (its net, route and
additional files and its ``begin`` / ``end`` window are used; ``route_files`` replace its routes),
or a ``.net.xml`` with ``route_files``.

A scenarios folder (``$MARL_TSC_SCENARIOS``, e.g. RESCO's maps: docs/scenarios.md) holds one
folder per scenario, ``NAME/NAME.sumocfg``; with it set, ``net="cologne3"`` is the ``.sumocfg``
of its folder ``cologne3``. A generated or shipped name always wins over a folder's.
"""

from __future__ import annotations

import itertools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

from generators import named
from marl_tsc.files import package_data, parse_xml
from marl_tsc.topology import Network, NetworkFileError

PATTERNS = ("P1", "P2", "P3", "P4")
DEFAULT_PATTERN = "P1"
NAMED_DEMANDS = {"single": PATTERNS}  # shipped in networks/


SCENARIOS_VARIABLE = "MARL_TSC_SCENARIOS"
"""The environment variable naming a folder of scenarios, one ``NAME/NAME.sumocfg`` each."""


def networks_dir() -> Path:
    """The folder of shipped scenarios."""
    return Path(os.environ.get("MARL_TSC_NETWORKS", package_data("networks")))


def scenarios_dir() -> Path | None:
    """The folder that ``$MARL_TSC_SCENARIOS`` names, or None where it is unset or empty."""
    folder = os.environ.get(SCENARIOS_VARIABLE, "")
    return Path(folder) if folder else None


def in_scenarios(net: str | os.PathLike) -> Path | None:
    """The ``.sumocfg`` that a bare name stands for in the scenarios folder
    (``$MARL_TSC_SCENARIOS/NAME/NAME.sumocfg``), or None: for a path, a generated or shipped name,
    or where the folder is unset or has no such scenario."""
    name, folder = str(net), scenarios_dir()
    if folder is None or not name or Path(name).name != name or "." in name or is_named(name):
        return None
    config = folder / name / f"{name}.sumocfg"
    return config if config.is_file() else None


@dataclass(frozen=True)
class Scenario:
    """A network with its demand.

    Attributes:
        name: short name for reports (``"single/P1"`` or the file stem).
        net_file: the ``.net.xml``.
        route_files: the ``.rou.xml`` files.
        begin: simulation time the episode starts at, seconds (a ``.sumocfg``'s ``begin``).
        end: simulation time the scenario ends at, seconds; None when it does not say.
        additional_files: further SUMO inputs a ``.sumocfg`` names (detectors, programs).
    """

    name: str
    net_file: Path
    route_files: tuple[Path, ...]
    begin: float = 0.0
    end: float | None = None
    additional_files: tuple[Path, ...] = ()

    @property
    def duration(self) -> int | None:
        """Seconds from ``begin`` to ``end``; None without an end."""
        return None if self.end is None else round(self.end - self.begin)


def _files(value: str | None, folder: Path) -> tuple[Path, ...]:
    names = (value or "").replace(",", " ").split()
    return tuple(Path(n) if Path(n).is_absolute() else folder / n for n in names)


def read_sumocfg(path: Path) -> Scenario:
    """The scenario of a SUMO configuration file: net, routes, additional files, begin / end.

    File names are relative to the configuration's folder, as SUMO reads them. Raises
    NetworkFileError naming the file when it is not a SUMO configuration or names no network.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise NetworkFileError(f"{path} is not well-formed XML ({err}); expected a SUMO .sumocfg") from err
    if root.tag not in ("configuration", "sumoConfiguration"):
        raise NetworkFileError(f"{path} has root element <{root.tag}>; expected a SUMO <configuration>")
    values = {child.tag: child.get("value") for section in root for child in section}
    folder = path.parent
    nets = _files(values.get("net-file"), folder)
    if len(nets) != 1:
        raise NetworkFileError(f"{path} must name exactly one net-file, got {[str(n) for n in nets]}")
    try:
        begin = float(values.get("begin") or 0.0)
        end = float(values["end"]) if values.get("end") else None
    except ValueError as err:
        raise NetworkFileError(f"{path}: begin / end must be numbers of seconds ({err})") from err
    if end is not None and end <= begin:
        raise NetworkFileError(f"{path}: end {end:g} s is not after begin {begin:g} s")
    return Scenario(
        name=path.name.removesuffix(".sumocfg"),
        net_file=nets[0],
        route_files=_files(values.get("route-files"), folder),
        begin=begin,
        end=end,
        additional_files=_files(values.get("additional-files"), folder),
    )


def is_named(net: str | os.PathLike) -> bool:
    """True for a network given by name (its demands are pattern names), False for a file."""
    return str(net) in NAMED_DEMANDS or named.is_named(str(net))


def is_config(net: str | os.PathLike) -> bool:
    """True for a SUMO configuration file (which carries its own demand), given as a path or by
    its name in the scenarios folder (:func:`in_scenarios`)."""
    return str(net).endswith(".sumocfg") or in_scenarios(net) is not None


@dataclass(frozen=True)
class Demand:
    """One demand of a network, decoded once from what the user typed.

    Attributes:
        label: its name in result tables: the pattern (``"P1"``), a route file's stem, or a
            ``.sumocfg``'s name (its own routes).
        pattern: the env's ``demand`` argument (a pattern name, or None for files).
        route_files: the env's ``route_files`` (route files replacing or giving the demand).
    """

    label: str
    pattern: str | None = None
    route_files: tuple[str, ...] = ()

    def env_kwargs(self, net: str | os.PathLike) -> dict:
        """``net``, ``demand`` and ``route_files`` of :class:`~marl_tsc.env.TrafficSignalEnv`."""
        return {"net": str(net), "demand": self.pattern, "route_files": list(self.route_files) or None}


def demands_of(net: str | os.PathLike, demands: list[str] | tuple[str, ...] | None = None) -> list[Demand]:
    """Decode the demands given for ``net``: pattern names on a named network (default P1-P4);
    on a ``.sumocfg`` its own routes (labelled by its name; route files replace them); on a
    ``.net.xml`` route files (required: ValueError otherwise)."""
    if is_named(net):
        return [Demand(str(d), str(d)) for d in demands or PATTERNS]
    own = Path(net).name.removesuffix(".sumocfg")
    if not demands:
        if is_config(net):
            return [Demand(own)]
        raise ValueError(
            f"net {str(net)!r} is a .net.xml: give its route files as demands (--demand a.rou.xml)"
        )
    decoded = []
    for demand in demands:
        if is_config(net) and not str(demand).endswith(".xml"):
            decoded.append(Demand(str(demand), str(demand)))  # the .sumocfg's own routes, by name
        else:
            decoded.append(Demand(Path(demand).name.removesuffix(".rou.xml"), None, (str(demand),)))
    return decoded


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
    if demand is None and is_named(net):
        demand = DEFAULT_PATTERN  # a named network's default demand; a file brings its own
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
    elif is_config(net):
        path = in_scenarios(net) or Path(net)
        if not path.is_file():
            raise FileNotFoundError(f"scenario file not found: {path}")
        scenario = read_sumocfg(path)
        if demand is not None and demand != scenario.name:
            raise ValueError(
                f"net {str(net)!r} carries its own routes; give no demand (or route_files=[...] "
                f"to replace them), got demand {demand!r}"
            )
        if routes:
            scenario = replace(scenario, route_files=routes)
        if not scenario.route_files:
            raise ValueError(f"{path} names no route-files; give route_files=[...]")
    else:
        path = Path(net)
        if path.suffix != ".xml" and not path.exists():
            folder = scenarios_dir()
            where = (
                f"; {folder / str(net) / (str(net) + '.sumocfg')} does not exist"
                if folder is not None
                else f"; to name a scenario folder's .sumocfg, set {SCENARIOS_VARIABLE} (docs/scenarios.md)"
            )
            raise ValueError(
                f"unknown net {str(net)!r}; expected {named.ACCEPTED}, or a path to a .sumocfg or .net.xml, "
                f"or a scenario of the scenarios folder{where}"
            )
        if not routes:
            raise ValueError(f"net {str(net)!r} is a file: give its demand as route_files=[...]")
        scenario = Scenario(path.name.removesuffix(".net.xml"), path, routes)
    for file in (scenario.net_file, *scenario.route_files, *scenario.additional_files):
        if not file.is_file():
            raise FileNotFoundError(f"scenario file not found: {file}")
    return scenario


def check_routes(route_file: Path, network: Network) -> None:
    """Raise NetworkFileError when ``route_file`` is not a SUMO route file, names an edge that
    the network lacks, or drives from one edge to another that it does not connect to (e.g. a
    U-turn the network has no connection for): SUMO would otherwise fail deep inside a run.
    A route nested in a vehicle or flow is named by that vehicle's or flow's id."""
    try:
        root = parse_xml(route_file).getroot()
    except ET.ParseError as err:
        raise NetworkFileError(
            f"{route_file} is not well-formed XML ({err}); expected a SUMO .rou.xml"
        ) from err
    if root.tag != "routes":
        raise NetworkFileError(f"{route_file} has root element <{root.tag}>; expected a SUMO <routes> file")
    for item in root:  # vehicles, flows, trips, routes; a nested route is named by its owner
        for element in (item, *item):
            what = f"{item.tag} {item.get('id')!r}"
            route = (element.get("edges") or "").split()
            ends = [
                element.get(k) for k in ("from", "to") if element.get(k) and element.tag in ("trip", "flow")
            ]
            for edge in route + ends:
                if edge not in network.edges:
                    raise NetworkFileError(
                        f"{route_file}: {what} uses edge {edge!r}, which is not in {network.path}"
                    )
            for here, there in itertools.pairwise(route):
                if network.successors and there not in network.successors.get(here, ()):
                    turn = " (a U-turn)" if network.edges[here][::-1] == network.edges[there] else ""
                    raise NetworkFileError(
                        f"{route_file}: {what} drives from edge {here!r} to {there!r}{turn}, but "
                        f"{network.path} connects no lane of {here!r} to {there!r}; fix the route "
                        "or add the connection"
                    )
