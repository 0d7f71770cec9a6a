"""Does the timing between two fixed programs decide whether cologne3's deadlock ring forms?

    python experiments/fixed_offsets.py --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --shift 360082 --offsets 0 10 20 30 40 50 60 70 80 --runs 120 --workers 2

Under the network's own programs (every light a 90-s cycle, offset 0) no cologne3 evaluation
run of 120 has the ring of U-turning vehicles on the 10.76-m edges between 360086 and 360082
(docs/cities.md, "Junction deadlocks"), while every adaptive controller has some. One
hypothesis was that the programs' fixed offsets never let the platoons from 360082 and 360086
meet there. This runs the same programs with the light ``--shift`` started later by each of
``--offsets`` (s; SUMO's ``offset`` attribute, the other lights unchanged) on the evaluation
seeds (100000 + run, as the benchmark) under preset ``--preset``'s env, and prints, per
offset, the mean delay (s/veh), the runs with a ring (metric ``deadlocked``) and the mean of
the others. The programs are written to one additional file per offset (programID
``offset_<k>``) in a temporary folder; nothing else changes. Result (docs/BENCHMARKS.md,
"cologne3's ring: which vehicles"): 2 rings in 1080 runs at offsets 0-80 s of 360082, so the
offset is not what keeps the programs clear of it; the order in which 360082 serves two
vehicles is (``junction_deadlock.py --watch``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from marl_tsc.evaluation import EVALUATION_SEED, episode_task, plan  # noqa: E402
from marl_tsc.executor import LocalPool  # noqa: E402
from marl_tsc.presets import load_preset  # noqa: E402
from marl_tsc.scenario import read_sumocfg  # noqa: E402


def shifted_programs(net_file: Path, shift: str, offset: float, out: Path) -> str:
    """Write every tlLogic of ``net_file`` to ``out`` as programID ``offset_<offset>``, light
    ``shift`` with ``offset`` s added to its offset; return the program id."""
    program = f"offset_{offset:g}"
    root = ET.Element("additional")
    lights = ET.parse(net_file).getroot().findall("tlLogic")
    if shift not in {tl.get("id") for tl in lights}:
        raise SystemExit(f"--shift: {net_file} has no traffic light {shift!r}")
    for tl in lights:
        tl.set("programID", program)
        if tl.get("id") == shift:
            tl.set("offset", f"{float(tl.get('offset', 0)) + offset:g}")
        root.append(tl)
    ET.ElementTree(root).write(out, encoding="utf-8", xml_declaration=True)
    return program


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--net", required=True, help="a .sumocfg")
    parser.add_argument("--shift", required=True, help="the traffic light whose program is shifted")
    parser.add_argument("--offsets", type=float, nargs="+", required=True, help="seconds added to its offset")
    parser.add_argument("--runs", type=int, default=120)
    parser.add_argument("--preset", default="resco_unblock_id")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)

    env_options = load_preset(args.preset).env
    net_file = read_sumocfg(Path(args.net)).net_file
    tasks, labels = [], {}
    with tempfile.TemporaryDirectory() as folder:
        for offset in args.offsets:
            path = Path(folder) / f"offset_{offset:g}.add.xml"
            program = shifted_programs(net_file, args.shift, offset, path)
            for task in plan(args.net, None, ["fixed"], args.runs, EVALUATION_SEED, env_options):
                options = {**task.env_options, "sumo_program": program, "additional_files": (str(path),)}
                task = dataclasses.replace(task, env_options=options, model=program)
                labels[(program, task.run)] = offset
                tasks.append(task)
        rows: dict[float, list[dict]] = {offset: [] for offset in args.offsets}
        for outcome in LocalPool(args.workers).run(episode_task, tasks):
            if outcome.error:
                raise SystemExit(f"{outcome.task.model} run {outcome.task.run}: {outcome.error}")
            rows[labels[(outcome.task.model, outcome.task.run)]].append(outcome.result)
    print(f"{args.shift} shifted by (s) | mean delay (s/veh) | runs with a ring | mean of the others")
    for offset, found in rows.items():
        ringed = [r for r in found if r["deadlocked"] > 0]
        others = [r["delay"] for r in found if r["deadlocked"] == 0]
        rest = f"{statistics.mean(others):.1f}" if others else "-"
        mean = statistics.mean(r["delay"] for r in found)
        print(f"{offset:g} | {mean:.1f} | {len(ringed)} of {len(found)} | {rest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
