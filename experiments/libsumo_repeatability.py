"""Does one seed give one simulation? The same scenario, several times, in one libsumo process
and as separate ``sumo`` processes.

    .venv/bin/python experiments/libsumo_repeatability.py \
        --net ../shared/scenarios/cologne1/cologne1.sumocfg --seed 100003 --runs 4

Runs the scenario (its own programs, no controller) ``--runs`` times with ``libsumo.start`` /
``close`` in this one process, then ``--runs`` times as a fresh ``sumo`` process each, every run
with the same ``--seed``, teleports off and any ``--sumo-arg``, and prints per run the hash of
its tripinfo records (the file's header, which holds the date, left out) and the number of
trips. One seed should give one hash. This is SUMO alone: marl_tsc is not imported.

``--evaluation CONTROLLER`` instead runs marl_tsc's evaluation episodes (``episode_task``, which
runs each episode in a fresh simulator process, :mod:`marl_tsc.isolation`) of that controller
for runs 0 .. ``--runs``-1 forwards, then backwards, in this one process, and prints each run's
delay in both orders: they must agree.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path


def _digest(tripinfo: Path) -> tuple[str, int]:
    records = [line for line in tripinfo.read_text().splitlines() if "<tripinfo " in line]
    return hashlib.sha256("\n".join(records).encode()).hexdigest()[:12], len(records)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", required=True, help="a .sumocfg")
    parser.add_argument("--seed", type=int, default=100003)
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--sumo-arg", action="append", default=[], help="an extra SUMO argument")
    parser.add_argument("--evaluation", metavar="CONTROLLER", help="run marl_tsc evaluation episodes")
    args = parser.parse_args(argv)
    if args.evaluation:
        return _evaluation_orders(args.net, args.evaluation, args.runs)
    import libsumo
    import sumo

    binary = str(Path(sumo.SUMO_HOME) / "bin" / "sumo")
    folder = Path(tempfile.mkdtemp(prefix="repeatability_"))
    ends = [float(e.get("value")) for e in ET.parse(args.net).getroot().iter("end")]
    end = ends[0] if ends else float("inf")
    options = ["-c", args.net, "--seed", str(args.seed), "--time-to-teleport", "-1", "--no-step-log"]
    options += ["--no-warnings", *args.sumo_arg]
    print("| run | how | tripinfo hash | trips |\n|---|---|---|---|")
    for run in range(args.runs):
        out = folder / f"libsumo_{run}.xml"
        libsumo.start(["sumo", *options, "--tripinfo-output", str(out)])
        while libsumo.simulation.getMinExpectedNumber() > 0 and libsumo.simulation.getTime() < end:
            libsumo.simulationStep()
        libsumo.close()
        print(f"| {run} | libsumo, one process | {' | '.join(map(str, _digest(out)))} |", flush=True)
    for run in range(args.runs):
        out = folder / f"sumo_{run}.xml"
        subprocess.run([binary, *options, "--tripinfo-output", str(out)], check=True, capture_output=True)
        print(f"| {run} | sumo, own process | {' | '.join(map(str, _digest(out)))} |", flush=True)
    return 0


def _evaluation_orders(net: str, controller: str, runs: int) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from marl_tsc.evaluation import episode_task, plan

    tasks = plan(net, None, [controller], runs)
    forwards = [episode_task(t)["delay"] for t in tasks]
    backwards = [episode_task(t)["delay"] for t in reversed(tasks)][::-1]
    print("| run | delay, runs in order | delay, runs in reverse | same |\n|---|---|---|---|")
    for run, (a, b) in enumerate(zip(forwards, backwards, strict=True)):
        print(f"| {run} | {a:.4f} | {b:.4f} | {a == b} |")
    same = sum(a == b for a, b in zip(forwards, backwards, strict=True))
    print(f"{same} of {runs} runs agree")
    return 0 if same == runs else 1


if __name__ == "__main__":
    sys.exit(main())
