"""Two remedies for the runs that lock up: SUMO's junction-blocker release time, a maximum green.

    .venv/bin/python experiments/deadlock_remedies.py --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --benchmark results/resco_tuned/cologne3 --seconds 5 15 60 --max-green 0 120 --runs 20 \
        --out results/deadlock_remedies

Preset ``resco_unblock`` (default ``--preset``) releases junction deadlocks with SUMO's
``--ignore-junction-blocker 60``: a vehicle that has stood inside a junction for 60 s is no
longer waited for by the vehicles crossing its path. This script evaluates the benchmark's
trained models (``--benchmark DIR``: its ``models/s*/``, the validation-selected checkpoint of
each) and its tuned max-pressure and lqf (``DIR/tuning/tuned.json``) on the same evaluation seeds
with every release time of ``--seconds`` (the env's ``sumo_args`` changed, nothing else) and
prints, per release time and controller, the mean delay (s/veh), the worst run and the
gridlocked runs. ``--max-green`` adds, for every model, a variant with the controller option
``max_green`` (seconds; 0: none): a green the model has held that long must end. The models were
trained under the preset's own release time and without a maximum green; only the evaluation
changes. ``--validation`` runs on the validation seeds (200000+), to choose a remedy there.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from marl_tsc.evaluation import evaluate  # noqa: E402
from marl_tsc.learner import model_to_use  # noqa: E402
from marl_tsc.metrics import GRIDLOCK_QUEUE  # noqa: E402
from marl_tsc.presets import load_preset  # noqa: E402
from marl_tsc.seeds import EVALUATION_BASE, VALIDATION_BASE  # noqa: E402
from marl_tsc.tables import markdown_table  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", required=True, help="the scenario (.sumocfg)")
    parser.add_argument("--benchmark", type=Path, required=True, help="a benchmark's scenario folder")
    parser.add_argument("--seconds", type=float, nargs="+", required=True, help="release times (s)")
    parser.add_argument("--preset", default="resco_unblock")
    parser.add_argument("--max-green", type=float, nargs="+", default=[0.0], help="seconds (0: none)")
    parser.add_argument("--validation", action="store_true", help="validation seeds, not evaluation")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    preset = load_preset(args.preset)
    options: dict[str, dict] = {}
    for folder in sorted((args.benchmark / "models").glob("s*")):
        model = {"controller": "dqn", "checkpoint": str(model_to_use(folder / "model.pt"))}
        for limit in args.max_green:
            label = f"dqn_{folder.name}" + (f"_max{limit:g}" if limit else "")
            options[label] = {**model, **({"max_green": limit} if limit else {})}
    tuned_file = args.benchmark / "tuning" / "tuned.json"
    tuned = json.loads(tuned_file.read_text()) if tuned_file.exists() else {}
    for baseline in ("max_pressure", "lqf"):
        options[baseline] = {"controller": baseline, **tuned.get(baseline, {})}
    rows = []
    for seconds in args.seconds:
        env = {**preset.env, "sumo_args": ["--ignore-junction-blocker", f"{seconds:g}"]}
        result = evaluate(
            args.net, None, list(options), args.runs, args.out / f"release_{seconds:g}", workers=args.workers,
            seed=VALIDATION_BASE if args.validation else EVALUATION_BASE, reference=None, env_options=env,
            controller_options=options,
        )  # fmt: skip
        for controller in options:
            mine = [r for r in result.rows if r["controller"] == controller]
            delay = sum(float(r["delay"]) for r in mine) / len(mine)
            locked = sum(float(r["avg_queue"]) > GRIDLOCK_QUEUE for r in mine)
            worst = max(float(r["delay"]) for r in mine)
            rows.append([f"{seconds:g}", controller, f"{delay:.1f}", f"{worst:.1f}", f"{locked}/{len(mine)}"])
    header = ["release (s)", "controller", "delay s/veh (mean)", "worst run", "gridlocked runs"]
    print(markdown_table(header, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
