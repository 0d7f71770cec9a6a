"""Snapshot ensembles of a benchmark's kept models: for each training seed, the mean of the
Q-values of its last K validated models, on validation and evaluation seeds, beside a baseline.

    python experiments/ensembles.py --benchmark results/rel_keep/cologne3 \
        --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --preset experiments/ablation_cities/resco_city_release_keep.toml --sizes 3 4 \
        --runs 120 --validation-runs 10 --baseline lqf --baseline-options '{"upstream": true}' \
        --workers 2 --out results/rel_keep/ensembles

Reads the models a training kept at its validation checks (``models/s<seed>/model.epNNNN.pt``,
training option ``keep_validated``), writes each seed's ensemble of the last K of them as a
checkpoint (``ensembles/s<seed>_last<K>.pt``; :func:`marl_tsc.learner.ensemble_state`, the model
that training option ``ensemble = K`` would validate), and runs each on ``--validation-runs``
validation seeds (200000 + r; the first 3 are the training's checks) and ``--runs`` evaluation
seeds (100000 + r), with ``--baseline`` on the evaluation seeds, in the env of ``--preset``.
Prints and writes ``ensembles.md``: per ensemble its members, validation means of the first 3
and of all validation runs, evaluation delay (s/veh), runs with a deadlock ring, and the
paired difference against the baseline (95% CI). The single models' rows are
``experiments/selection.py``'s. ``--from-snapshots``: the models are a training's snapshots
(``[train] ensemble``), as in ``selection.py``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from marl_tsc.evaluation import EVALUATION_SEED  # noqa: E402
from marl_tsc.files import json_object, write_text  # noqa: E402
from marl_tsc.learner import ensemble_state, load_checkpoint, save_state  # noqa: E402
from marl_tsc.seeds import VALIDATION_BASE  # noqa: E402

sys.path.insert(0, str(ROOT / "experiments"))
from selection import (  # noqa: E402
    SHOWN_VALIDATION,
    add_model_arguments,
    kept_from_snapshots,
    kept_models,
    paired_text,
    validate_and_evaluate,
)


def write_ensembles(benchmark: Path, sizes: list[int], out: Path) -> dict[str, tuple[Path, list[str]]]:
    """``s<seed>_last<K>`` -> (its checkpoint, the kept models it holds), for every seed with at
    least K kept models."""
    by_seed: dict[str, list[tuple[str, Path]]] = {}
    for name, path in kept_models(benchmark).items():  # sorted by episode within a seed
        by_seed.setdefault(name.split("_ep")[0], []).append((name, path))
    written = {}
    for seed, models in by_seed.items():
        for size in sizes:
            if len(models) < size:
                continue
            members = models[-size:]
            state = ensemble_state([load_checkpoint(path) for _, path in members])
            target = save_state(state, out / f"{seed}_last{size}.pt")
            written[f"{seed}_last{size}"] = (target, [name.split("_")[1] for name, _ in members])
    if not written:
        raise SystemExit(f"--sizes {sizes}: no seed under {benchmark} kept that many validated models")
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_model_arguments(parser)
    parser.add_argument("--sizes", type=int, nargs="+", default=[3], help="ensemble sizes K (>= 2)")
    parser.add_argument("--runs", type=int, default=120, help="evaluation runs per ensemble")
    parser.add_argument("--validation-runs", type=int, default=10)
    parser.add_argument("--baseline", default="lqf")
    parser.add_argument("--baseline-options", default="{}", help="its options, as JSON (a tuned row)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if min(args.sizes) < 2:
        raise SystemExit(f"--sizes: an ensemble holds at least 2 models, got {args.sizes}")
    if args.validation_runs < SHOWN_VALIDATION:
        raise SystemExit(f"--validation-runs must be >= {SHOWN_VALIDATION}, got {args.validation_runs}")
    try:  # every argument is checked before anything runs
        baseline_options = json_object("--baseline-options", args.baseline_options)
    except ValueError as err:
        raise SystemExit(str(err)) from err
    if args.from_snapshots:
        args.benchmark = kept_from_snapshots(args.benchmark, args.out / "kept")
    ensembles = write_ensembles(args.benchmark, args.sizes, args.out / "ensembles")
    models = {name: path for name, (path, _) in ensembles.items()}
    try:
        checks, runs = validate_and_evaluate(args, models, baseline_options)
    except ValueError as err:  # e.g. an --out that holds another configuration's runs
        raise SystemExit(str(err)) from err
    baseline = runs[args.baseline]

    def mean(rows: list[dict]) -> float:
        return statistics.mean(float(row["delay"]) for row in rows)

    lines = [
        f"# Snapshot ensembles: {args.benchmark}",
        "",
        f"Evaluation: {args.runs} runs (seeds {EVALUATION_SEED}+); validation: {args.validation_runs} runs "
        f"(seeds {VALIDATION_BASE}+; the first {SHOWN_VALIDATION} are the training's checks); baseline "
        f"{args.baseline} {args.baseline_options}: {mean(list(baseline.values())):.1f} s/veh.",
        "",
        f"| ensemble | members (episodes) | validation, mean of {SHOWN_VALIDATION} | mean of "
        f"{args.validation_runs} | eval delay | rings | vs {args.baseline} |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, (_, members) in ensembles.items():
        checked = [checks[name][r] for r in range(args.validation_runs)]
        rings = sum(1 for row in runs[name].values() if float(row["deadlocked"]) > 0)
        lines.append(
            f"| {name} | {', '.join(m.removeprefix('ep').lstrip('0') for m in members)} | "
            f"{mean(checked[:SHOWN_VALIDATION]):.2f} | {mean(checked):.2f} | "
            f"{mean(list(runs[name].values())):.1f} | {rings} | {paired_text(runs[name], baseline)} |"
        )
    text = "\n".join(lines) + "\n"
    write_text(args.out / "ensembles.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
