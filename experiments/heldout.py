"""The held-out cities: three real networks outside RESCO, chosen on 2026-12-24 before the city
recipe is final, to be run once with the frozen ``city`` preset (docs/cities.md, "Development
and held-out cities").

    git clone --depth 1 https://github.com/DLR-TS/sumo-scenarios   # EPL-2.0
    python -m experiments.heldout --scenarios sumo-scenarios --out results/heldout_configs
    python -m marl_tsc.benchmark --net results/heldout_configs/*.sumocfg --seeds 0 1 2 --out results/heldout

Writes one ``.sumocfg`` per city into ``--out`` that points at the checkout's files: its
network, its routes and the additional files that define vehicle types and stops, and the hour
of its demand as ``begin`` / ``end`` (the Bologna configurations name none). Outputs the
originals write (detectors, tripinfo) are left out, and so are Bologna's ``*_tls.add.xml``:
their "utopia" programs would replace the network's own, and the ``fixed`` baseline runs the
program the network file names (programID 0). Refuses a checkout that lacks a file.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class HeldOutCity:
    """One held-out city: files relative to the sumo-scenarios checkout, its hour in seconds."""

    name: str
    folder: str
    net: str
    routes: tuple[str, ...]
    additional: tuple[str, ...]
    begin: int
    end: int


HELD_OUT = (
    HeldOutCity(  # Bologna, Andrea Costa area: 7 lights; 8622 vehicles over 08:00-09:00, from counts
        "bologna_acosta",
        "bologna/acosta",
        "acosta_buslanes.net.xml",
        ("acosta.rou.xml", "acosta_busses.rou.xml"),
        ("acosta_vtypes.add.xml", "acosta_bus_stops.add.xml"),
        0,
        3600,
    ),
    HeldOutCity(  # Bologna, Pasubio area: 8 lights; 8664 vehicles over one hour, from counts
        "bologna_pasubio",
        "bologna/pasubio",
        "pasubio_buslanes.net.xml",
        ("pasubio.rou.xml", "pasubio_busses.rou.xml"),
        ("pasubio_vtypes.add.xml", "pasubio_bus_stops.add.xml"),
        0,
        3600,
    ),
    HeldOutCity(  # Berlin-Adlershof, Doerpfeldstrasse: 9 lights (8 agents); routeSampler from counts
        "berlin_doerpfeldstr",
        "Doerpfeldstr",
        "net.net.xml.gz",
        ("samplertrips.rou.xml",),
        (),
        50300,
        54100,
    ),
)


def check_files(city: HeldOutCity, scenarios: Path) -> None:
    """Raise SystemExit naming the first of ``city``'s files missing from ``scenarios``."""
    for name in (city.net, *city.routes, *city.additional):
        if not (scenarios / city.folder / name).is_file():
            raise SystemExit(
                f"--scenarios {scenarios}: {city.folder}/{name} is missing (expected DLR-TS/sumo-scenarios)"
            )


def write_config(city: HeldOutCity, scenarios: Path, out: Path) -> Path:
    """``out/{city.name}.sumocfg`` for ``city`` in the checkout ``scenarios`` (checked first)."""
    check_files(city, scenarios)
    folder = (scenarios / city.folder).resolve()
    additional = ",".join(str(folder / f) for f in city.additional)
    text = (
        "<configuration>\n  <input>\n"
        f'    <net-file value="{folder / city.net}"/>\n'
        f'    <route-files value="{",".join(str(folder / f) for f in city.routes)}"/>\n'
        + (f'    <additional-files value="{additional}"/>\n' if additional else "")
        + f'  </input>\n  <time>\n    <begin value="{city.begin}"/>\n    <end value="{city.end}"/>\n'
        "  </time>\n</configuration>\n"
    )
    path = out / f"{city.name}.sumocfg"
    path.write_text(text)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenarios", type=Path, required=True, help="a DLR-TS/sumo-scenarios checkout")
    parser.add_argument("--out", type=Path, required=True, help="folder for the .sumocfg files")
    args = parser.parse_args(argv)
    for city in HELD_OUT:  # every file found before any is written
        check_files(city, args.scenarios)
    args.out.mkdir(parents=True, exist_ok=True)
    for city in HELD_OUT:
        print(write_config(city, args.scenarios, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
