"""A real network of many signals from an OpenStreetMap extract: netconvert, random trips, a
``.sumocfg`` any marl_tsc command takes.

    git clone https://github.com/DLR-TS/sumo-scenarios    # EPL-2.0; map data (c) OpenStreetMap, ODbL
    python -m experiments.osm_scenario \
        --osm sumo-scenarios/TestfeldNDS/osm/TestfeldNDS_main_roads.osm.xml.gz --out results/nds
    python -m experiments.speed --nets results/nds/nds.sumocfg --delta 5 --timing fixed_step \
        --repeats 1 --horizon 300

The network keeps the roads passenger cars may use, in one connected component, with signals
guessed from OSM's tags, joined where they stand close together and given SUMO's static
programs (``--tls.default-type static``). Demand: ``randomTrips.py`` from the fringe
(``--fringe-factor 10``), one trip every ``--period`` seconds (0.5 s: 7200 vehicles an hour),
of at least ``--min-distance`` (1000 m), each checked routable (``--validate``), seeded. The
built files (7 MB for the Lower Saxony test field of the example) are not committed: the map is
the user's.
Prints the number of signals (``tlLogic``) and edges.
"""

from __future__ import annotations

import argparse
import gzip
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from marl_tsc.sim import sumo_home

NETCONVERT_OPTIONS = (
    "--geometry.remove",
    "--roundabouts.guess",
    "--ramps.guess",
    "--tls.guess-signals",
    "--tls.discard-simple",
    "--tls.join",
    "--tls.default-type",
    "static",
    "--junctions.join",
    "--keep-edges.by-vclass",
    "passenger",
    "--keep-edges.components",
    "1",
    "--remove-edges.by-type",
    "highway.track,highway.unsurfaced,highway.service",
    "--no-turnarounds.except-turnlane",
    "--no-warnings",
)


def run(command: list[str], what: str) -> None:
    """Run ``command``; exit with its stderr's last lines, naming ``what`` failed."""
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-5:])
        raise SystemExit(f"{what} failed (exit {done.returncode}):\n{tail}")


def count_signals(net_file: Path) -> tuple[int, int]:
    """(tlLogic elements, non-internal edges) of a (gzipped) SUMO network."""
    signals = edges = 0
    with gzip.open(net_file) as stream:
        for _, element in ET.iterparse(stream):
            if element.tag == "tlLogic":
                signals += 1
            elif element.tag == "edge" and element.get("function") != "internal":
                edges += 1
            element.clear()
    return signals, edges


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--osm", type=Path, required=True, help="an OSM extract (.osm.xml or .osm.xml.gz)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the network, routes and .sumocfg")
    parser.add_argument("--name", default="nds", help="file stem of what is written")
    parser.add_argument("--end", type=int, default=900, help="last departure, s")
    parser.add_argument("--period", type=float, default=0.5, help="seconds between departures")
    parser.add_argument("--min-distance", type=float, default=1000.0, help="shortest trip, m (straight line)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if not args.osm.is_file():
        raise SystemExit(f"--osm {args.osm}: no such file (expected an OpenStreetMap extract)")
    args.out.mkdir(parents=True, exist_ok=True)
    home = sumo_home()
    net = args.out / f"{args.name}.net.xml.gz"
    trips = args.out / f"{args.name}.trips.xml"
    run(
        [str(home / "bin" / "netconvert"), "--osm-files", str(args.osm), "-o", str(net), *NETCONVERT_OPTIONS],
        "netconvert",
    )
    run(
        [
            sys.executable,
            str(home / "tools" / "randomTrips.py"),
            "-n",
            str(net),
            "-o",
            str(trips),
            "-r",
            str(args.out / f"{args.name}.rou.xml"),  # --validate routes them; SUMO reads the trips
            "-b",
            "0",
            "-e",
            str(args.end),
            "-p",
            str(args.period),
            "--seed",
            str(args.seed),
            "--fringe-factor",
            "10",
            "--min-distance",
            str(args.min_distance),
            "--validate",
        ],
        "randomTrips.py",
    )
    config = args.out / f"{args.name}.sumocfg"
    config.write_text(
        "<configuration>\n  <input>\n"
        f'    <net-file value="{net.name}"/>\n    <route-files value="{trips.name}"/>\n'
        f'  </input>\n  <time>\n    <begin value="0"/>\n    <end value="{args.end + 3600}"/>\n'
        "  </time>\n</configuration>\n"
    )
    signals, edges = count_signals(net)
    print(f"{config}: {signals} signals, {edges} edges")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
