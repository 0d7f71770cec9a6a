"""A benchmark's models and a baseline on the same scenario with some vehicles taken out of its
demand: how they compare where those vehicles cannot cause what they cause.

    python experiments/without_vehicles.py --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --drop 82062_389_0 --benchmark results/resco_id_fresh/cologne3 --preset resco_unblock_id \
        --baseline lqf --baseline-options '{"upstream": true}' --runs 120 --workers 2 \
        --out results/without_82062

On cologne3 every deadlock ring holds vehicle ``82062_389_0`` (docs/cities.md, "Junction
deadlocks"), so without it no ring can form and a comparison of the learner and tuned lqf on
common random numbers measures how they drive, not how often they meet that coincidence. This
writes the scenario's route files without the ``--drop`` vehicles (each must be in them) and a
copy of its ``.sumocfg`` that uses them, in ``--out`` (written atomically; the network and the
window stay the scenario's), then evaluates every model of ``--benchmark``
(``models/s<seed>/model.best.pt``, the validation-selected ones) and ``--baseline`` on
``--runs`` evaluation seeds (100000 + r) in ``--preset``'s env, and prints per controller the
mean delay (s/veh), the runs with a ring and the paired difference to the baseline (95% CI).
A diagnostic on a changed demand: its numbers are not the scenario's benchmark. Without
``--drop`` the scenario runs as it is: a benchmark's models against one baseline
configuration other than the tuned one (a sensitivity check of the tuning), e.g.

    python experiments/without_vehicles.py --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --benchmark results/release/cologne3 --preset resco_city_release --baseline lqf \
        --baseline-options '{"upstream": true}' --runs 120 --workers 2 --out results/lqf_upstream
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from marl_tsc.evaluation import evaluate  # noqa: E402
from marl_tsc.files import json_object, write_text  # noqa: E402
from marl_tsc.learner import model_to_use  # noqa: E402
from marl_tsc.presets import load_preset  # noqa: E402
from marl_tsc.scenario import read_sumocfg  # noqa: E402
from marl_tsc.stats import ci_text, paired_differences  # noqa: E402


def write_scenario(config: Path, drop: set[str], out: Path) -> Path:
    """``out/<name>.sumocfg``: the scenario of ``config`` with the vehicles ``drop`` removed
    from its route files (copies in ``out``); SystemExit naming any vehicle not found."""
    scenario = read_sumocfg(config)
    found: set[str] = set()
    trees = {}
    for path in scenario.route_files:
        root = ET.parse(path).getroot()
        for vehicle in [v for v in root if v.get("id") in drop]:
            found.add(vehicle.get("id"))
            root.remove(vehicle)
        trees[out / Path(path).name] = root
    missing = sorted(drop - found)
    if missing:  # before anything is written
        raise SystemExit(f"--drop: {missing} not in the route files of {config}")
    routes = [write_text(target, ET.tostring(root, encoding="unicode")) for target, root in trees.items()]
    end = f'<end value="{scenario.end:g}"/>' if scenario.end is not None else ""
    text = (
        "<configuration><input>"
        f'<net-file value="{Path(scenario.net_file).resolve()}"/>'
        f'<route-files value="{",".join(str(r.resolve()) for r in routes)}"/>'
        f'</input><time><begin value="{scenario.begin:g}"/>{end}</time></configuration>'
    )
    return write_text(out / config.name, text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--net", type=Path, required=True, help="the scenario (.sumocfg)")
    parser.add_argument(
        "--drop", nargs="*", default=[], help="vehicle ids to take out of the demand (none: the scenario)"
    )
    parser.add_argument("--benchmark", type=Path, required=True, help="a benchmark's scenario folder")
    parser.add_argument("--preset", required=True, help="the preset the models were trained with")
    parser.add_argument("--baseline", default="lqf")
    parser.add_argument("--baseline-options", default="{}", help="its options, as JSON (a tuned row)")
    parser.add_argument("--runs", type=int, default=120)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)

    models = {
        f"dqn_{folder.name}": model_to_use(folder / "model.pt")
        for folder in sorted(args.benchmark.glob("models/s*"))
        if (folder / "model.pt").is_file()
    }
    if not models:
        raise SystemExit(f"--benchmark: no models (models/s*/model.pt) under {args.benchmark}")
    try:
        baseline_options = json_object("--baseline-options", args.baseline_options)
    except ValueError as err:
        raise SystemExit(str(err)) from err
    config = write_scenario(args.net, set(args.drop), args.out) if args.drop else args.net
    options = {name: {"controller": "dqn", "checkpoint": str(path)} for name, path in models.items()}
    options[args.baseline] = baseline_options
    result = evaluate(
        str(config), None, [*models, args.baseline], args.runs, args.out / "evaluation",
        env_options=load_preset(args.preset).env, controller_options=options, workers=args.workers,
        progress=False, reference=None,
    )  # fmt: skip
    runs: dict[str, dict[int, dict]] = {}
    for row in result.rows:
        runs.setdefault(row["controller"], {})[int(row["run"])] = row
    baseline = runs[args.baseline]
    lines = [
        f"{args.net.name} {'without ' + ', '.join(args.drop) if args.drop else 'as it is'}, preset "
        f"{args.preset}: {args.runs} evaluation runs; {args.baseline} {json.dumps(baseline_options)}",
        "",
        f"| controller | delay (s/veh) | runs with a ring | rings released | vs {args.baseline} |",
        "|---|---|---|---|---|",
    ]
    for name, rows in runs.items():
        mean = statistics.mean(float(r["delay"]) for r in rows.values())
        ringed = sum(1 for r in rows.values() if float(r["deadlocked"]) > 0)
        released = sum(1 for r in rows.values() if float(r["released"]) > 0)
        vs = ""
        if name != args.baseline:
            delays = {run: float(row["delay"]) for run, row in rows.items()}
            reference = {run: float(row["delay"]) for run, row in baseline.items()}
            vs = ci_text(paired_differences(delays, reference))
        lines.append(f"| {name} | {mean:.1f} | {ringed} | {released} | {vs} |")
    text = "\n".join(lines) + "\n"
    write_text(args.out / "without_vehicles.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
