"""The learner against the tuned baselines, on the evaluation seeds, per independent metric.

    .venv/bin/python -m experiments.tuned_comparison --replication results/robust3 \\
        --tuned results/tuning/tuned.json --runs 50 --out results/tuned_comparison

For each pattern, the replication's matched models (trained on the pattern; on P4 the P1
models, as in Fig. 5), with their validation-selected checkpoints, run beside every baseline
with the options ``experiments/tune_baselines.py`` selected for that pattern on validation
seeds, on the evaluation seeds 100000 + r (common random numbers), in the replication's env.
Writes ``comparison.csv`` (paired differences per seed, baseline and metric) and
``comparison.md``: per pattern, tuned baseline and metric family (lane queue ``avg_queue``,
trip delay ``delay``, stopped time ``waiting_time``), the seeds whose model is significantly
lower (paired 95% CI below 0), significantly higher, and the mean improvement.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from marl_tsc.evaluation import evaluate
from marl_tsc.files import write_csv, write_text
from marl_tsc.learner import model_to_use
from marl_tsc.paper import FIG5_MODEL, model_name, seed_label
from marl_tsc.stats import paired
from marl_tsc.tables import markdown_table

FAMILIES = ("avg_queue", "delay", "waiting_time")


def _options(options: dict) -> dict:
    """JSON lists back to the tuples the controllers take."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in options.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--replication", type=Path, required=True, help="a replicate --out folder")
    parser.add_argument("--tuned", type=Path, required=True, help="tuned.json of tune_baselines.py")
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--out", type=Path, default=Path("results/tuned_comparison"))
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    results = json.loads((args.replication / "results.json").read_text())
    tuned = json.loads(args.tuned.read_text())
    seeds = results["seeds"]
    rows, verdicts = [], []
    for pattern, baselines in tuned.items():
        checkpoints = {
            s: args.replication / "models" / f"{model_name(FIG5_MODEL[pattern], s)}.pt" for s in seeds
        }
        models = {
            seed_label(s): {"controller": "dqn", "checkpoint": str(model_to_use(c))}
            for s, c in checkpoints.items()
        }
        options = {f"{b}_tuned": {"controller": b, **_options(o)} for b, o in baselines.items()}
        evaluation = evaluate(
            "single", [pattern], [*models, *options], args.runs, args.out / f"eval_{pattern}",
            workers=args.workers, reference=None, env_options=results["env_options"],
            controller_options={**models, **options},
        )  # fmt: skip
        for baseline in options:
            pairs = [p for p in paired(evaluation.rows, FAMILIES, baseline) if p["controller"] in models]
            rows += pairs
            for metric in FAMILIES:
                mine = [p for p in pairs if p["metric"] == metric]
                verdicts.append(
                    {
                        "pattern": pattern,
                        "baseline": baseline,
                        "metric": metric,
                        "seeds": len(mine),
                        "better": sum(p["ci95_high"] < 0 for p in mine),
                        "worse": sum(p["ci95_low"] > 0 for p in mine),
                        "improvement_pct": sum(p["improvement_pct"] for p in mine) / len(mine),
                        "lowest_pct": min(p["improvement_pct"] for p in mine),
                    }
                )
    write_csv(args.out / "comparison.csv", rows)
    table = [
        [v["pattern"], v["baseline"], v["metric"], f"{v['better']}/{v['seeds']}", v["worse"],
         f"{v['improvement_pct']:.1f}%", f"{v['lowest_pct']:.1f}%"]
        for v in verdicts
    ]  # fmt: skip
    header = [
        "pattern",
        "tuned baseline",
        "metric",
        "seeds better",
        "seeds worse",
        "mean improvement",
        "lowest",
    ]
    text = "\n".join(
        [
            "# The learner against tuned baselines",
            "",
            f"Replication {args.replication} (preset {results['preset']}, training seeds {seeds}); tuned "
            f"options {args.tuned}; {args.runs} evaluation runs (seeds 100000+) per controller and pattern.",
            "",
            markdown_table(header, table),
            "",
        ]
    )
    write_text(args.out / "comparison.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
