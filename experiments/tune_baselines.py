"""Tune the baselines on validation seeds, with the learner's selection rule.

    .venv/bin/python -m experiments.tune_baselines --out results/tuning --runs 10

Every configuration of every baseline's grid (:data:`GRIDS`) runs on the paper intersection,
patterns P1-P4, on validation seeds 200000 + r (never the evaluation seeds 100000 + r), in the
env of ``--preset`` (its delta and yellow; default ``robust``, the learner it is compared with).
Per pattern the configuration with the lowest mean ``avg_queue`` is kept: the rule by which the
learner's model is selected (``validate_every``). Writes ``search.csv`` (every configuration's
means), ``tuned.json`` (per pattern and baseline: the options of the selected configuration) and
``tuning.md`` into ``--out``; each pattern's evaluation folder is ``--out/eval_{pattern}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from marl_tsc.files import write_csv, write_json, write_text
from marl_tsc.presets import load_preset
from marl_tsc.seeds import VALIDATION_BASE
from marl_tsc.tables import markdown_table
from marl_tsc.tuning import configurations, tune

GRIDS: dict[str, dict[str, list]] = {
    "fixed": {
        "cycle_bounds": [[30.0, 60.0], [30.0, 120.0], [40.0, 90.0], [60.0, 150.0]],
        "min_green": [5.0, 10.0],
        "ring": ["paired", "split"],
        "time_of_day": [False, True],  # one plan per period of constant demand (P4's three)
    },
    "actuated": {
        "max_gap": [2.0, 3.0, 5.0],
        "passing_time": [1.9, 3.0],
        "detector_gap": [2.0, 4.0],
        "min_green": [5.0, 10.0],
        "max_green": [30.0, 60.0],
        "ring": ["paired", "split"],
    },
    "delay_based": {
        "min_time_loss": [0.5, 1.0, 2.0],
        "detector_range": [50.0, 100.0],
        "min_green": [5.0, 10.0],
        "max_green": [30.0, 60.0],
        "ring": ["paired", "split"],
    },
    "max_pressure": {"weighting": ["link", "movement", "lane"]},
    "lqf": {},
}
"""Per baseline, every option's candidate values (the grid is their product)."""
PATTERNS = ("P1", "P2", "P3", "P4")
_GREENS = {"min_green": 5.0, "max_green": 60.0, "ring": "paired"}
DEFAULTS = {
    "fixed": {"cycle_bounds": [30.0, 120.0], "min_green": 5.0, "ring": "paired", "time_of_day": False},
    "actuated": {"max_gap": 5.0, "passing_time": 1.9, "detector_gap": 2.0, **_GREENS},
    "delay_based": {"min_time_loss": 1.0, "detector_range": 100.0, **_GREENS},
    "max_pressure": {"weighting": "link"},
    "lqf": {},
}
"""The grid point equal to each controller's defaults: the untuned baseline, for comparison."""
REPORTED = ("avg_queue", "delay", "waiting_time")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("results/tuning"))
    parser.add_argument("--runs", type=int, default=10, help="validation runs per configuration and pattern")
    parser.add_argument("--preset", default="robust", help="the env (delta, yellow) of this preset")
    parser.add_argument("--patterns", nargs="+", default=list(PATTERNS))
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--only", nargs="+", default=None, help="tune only these baselines")
    args = parser.parse_args(argv)
    env_options = {k: v for k, v in load_preset(args.preset).env.items() if k in ("delta", "yellow")}
    grids = {b: g for b, g in GRIDS.items() if args.only is None or b in args.only}
    configs = configurations(grids)
    rows, tuned = [], {}
    for pattern in args.patterns:
        found = tune(
            "single", [pattern], grids, args.runs, args.out / f"eval_{pattern}", metric="avg_queue",
            env_options=env_options, workers=args.workers,
        )  # fmt: skip
        rows += [{"pattern": pattern, **{k: r[k] for k in ("baseline", "label", "options", *REPORTED)}}
                 for r in found.rows]  # fmt: skip
        for baseline, best in found.best.items():
            same = (r for r in found.rows if r["baseline"] == baseline)
            default = next((r for r in same if json.loads(r["options"]) == DEFAULTS[baseline]), None)
            tuned.setdefault(pattern, {})[baseline] = {"best": best, "default": default}
    write_csv(args.out / "search.csv", rows)
    selected = {p: {b: json.loads(t["best"]["options"]) for b, t in bs.items()} for p, bs in tuned.items()}
    write_json(args.out / "tuned.json", selected)
    table = []
    for p, baselines in tuned.items():
        for b, t in baselines.items():
            default = f"{t['default']['avg_queue']:.3f}" if t["default"] else "-"
            best = t["best"]
            table.append(
                [p, b, f"{best['avg_queue']:.3f}", f"{best['delay']:.2f}", f"`{best['options']}`", default]
            )
    header = [
        "pattern",
        "baseline",
        "avg_queue (tuned)",
        "delay s (tuned)",
        "selected options",
        "avg_queue (defaults)",
    ]
    command = " ".join(argv if argv is not None else sys.argv[1:])
    text = "\n".join(
        [
            "# Baseline tuning",
            "",
            f"Command: `python -m experiments.tune_baselines {command}`; {args.runs} validation runs "
            f"(seeds {VALIDATION_BASE}+) per configuration and pattern; env {env_options}; "
            f"{len(configs)} configurations.",
            "",
            markdown_table(header, table),
            "",
        ]
    )
    write_text(args.out / "tuning.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
