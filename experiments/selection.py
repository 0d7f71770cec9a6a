"""Model selection on a benchmark's kept models: which validated model would each rule keep, and
how does each model do on the evaluation seeds?

    python experiments/selection.py --benchmark results/sel_id_keep/cologne3 \
        --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --preset experiments/ablation_cities/resco_unblock_id_keep.toml \
        --runs 120 --validation-runs 10 --baseline lqf --baseline-options '{"upstream": true}' \
        --workers 2 --out results/sel_id_keep/selection

Reads every model a training kept at its validation checks (``models/s<seed>/model.epNNNN.pt``,
training option ``keep_validated``), runs each on ``--validation-runs`` validation seeds
(200000 + r, the seeds model selection uses: the first 3 are the checks the training ran) and
on ``--runs`` evaluation seeds (100000 + r, as the benchmark), with ``--baseline`` on the same
evaluation seeds, in the env of ``--preset``. Then, per training seed, the model each rule
keeps and its evaluation delay (s/veh), with the paired difference against the baseline (95%
CI): the mean of the first 3 validation runs (the benchmark's rule), their median, the mean and
the median of all validation runs, and, as a ceiling that no rule can reach without the
evaluation seeds, the model with the lowest evaluation delay. Every model's row gives its
validation scores, evaluation delay, runs with a deadlock ring (metric ``deadlocked``) and the
mean of the others. Writes ``validation/`` and ``evaluation/`` (evaluation folders, resumable)
and ``selection.md`` in ``--out``. ``--from-snapshots``: a training run with ``[train] ensemble``
and without ``keep_validated`` still holds its last validated models, as the snapshots in
``model.pt``; they and the selected model are written out as kept models under
``--out/kept/`` first (:func:`kept_from_snapshots`).
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from marl_tsc.evaluation import EVALUATION_SEED, evaluate  # noqa: E402
from marl_tsc.files import json_object, write_text  # noqa: E402
from marl_tsc.learner import best_checkpoint, load_checkpoint, model_state, save_state  # noqa: E402
from marl_tsc.presets import load_preset  # noqa: E402
from marl_tsc.seeds import VALIDATION_BASE  # noqa: E402
from marl_tsc.stats import ci_text, paired_differences  # noqa: E402

KEPT = re.compile(r"model\.ep(\d+)\.pt$")
SHOWN_VALIDATION = 3  # the benchmark's validation_runs


def kept_models(benchmark: Path) -> dict[str, Path]:
    """``s<seed>_ep<episode>`` -> the kept model, for every training seed's validated models."""
    found = {}
    for path in sorted(benchmark.glob("models/s*/model.ep*.pt")):
        match = KEPT.search(path.name)
        if match:
            found[f"{path.parent.name}_ep{int(match.group(1)):03d}"] = path
    if not found:
        raise SystemExit(f"--benchmark: no kept models (models/s*/model.ep*.pt) under {benchmark}")
    return found


def kept_from_snapshots(benchmark: Path, out: Path) -> Path:
    """For a benchmark trained with ``[train] ensemble`` and without ``keep_validated``: write
    each training seed's snapshots (the last validated models, held in ``models/s<seed>/model.pt``)
    and its selected single model (``model.best.pt``, when it is one) as kept models
    (``out/models/s<seed>/model.epNNNN.pt``; no replay memory), and return ``out``, a scenario
    folder :func:`kept_models` reads."""
    written = 0
    for last_path in sorted(benchmark.glob("models/s*/model.pt")):
        last = load_checkpoint(last_path)
        if not last.get("snapshots"):
            continue
        models = {episode: (weights, last["counters"]) for episode, weights in last["snapshots"]}
        best_path = best_checkpoint(last_path)
        if best_path.exists():
            best = load_checkpoint(best_path)
            if "ensemble" not in best:
                models.setdefault(best["counters"]["episode"], (best["q"], best["counters"]))
        for episode, (weights, counters) in models.items():
            state = model_state(last, q=weights, counters={**counters, "episode": episode})
            save_state(state, out / "models" / last_path.parent.name / f"model.ep{episode:04d}.pt")
            written += 1
    if not written:
        raise SystemExit(f"--from-snapshots: no training under {benchmark} holds snapshots (model.pt)")
    return out


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments that say which models to read and how to run them (this script's and
    ``ensembles.py``'s)."""
    parser.add_argument("--benchmark", type=Path, required=True, help="a benchmark's scenario folder")
    parser.add_argument(
        "--from-snapshots",
        action="store_true",
        help="read the models from the trainings' snapshots ([train] ensemble) instead of kept files",
    )
    parser.add_argument("--net", required=True, help="the scenario (.sumocfg)")
    parser.add_argument("--preset", required=True, help="the preset the models were trained with")


def rows_by_run(rows: list[dict]) -> dict[str, dict[int, dict]]:
    """controller -> run -> row."""
    table: dict[str, dict[int, dict]] = defaultdict(dict)
    for row in rows:
        table[row["controller"]][int(row["run"])] = row
    return table


def paired_text(ours: dict[int, dict], theirs: dict[int, dict]) -> str:
    """Ours minus theirs in delay, run by run: mean and 95% CI."""
    return ci_text(paired_differences(_delays(ours), _delays(theirs)))


def _delays(rows: dict[int, dict]) -> dict[int, float]:
    return {run: float(row["delay"]) for run, row in rows.items()}


def validate_and_evaluate(
    args: argparse.Namespace, models: dict[str, Path], baseline_options: dict
) -> tuple[dict[str, dict[int, dict]], dict[str, dict[int, dict]]]:
    """Run ``models`` (name -> checkpoint) on ``args.validation_runs`` validation seeds and, with
    ``args.baseline``, on ``args.runs`` evaluation seeds, in the env of ``args.preset``, into
    ``args.out / "validation"`` and ``/ "evaluation"`` (resumable); the rows of each, by
    controller and run (:func:`rows_by_run`)."""
    env = load_preset(args.preset).env
    options = {name: {"controller": "dqn", "checkpoint": str(path)} for name, path in models.items()}
    common = {"env_options": env, "workers": args.workers, "progress": False, "reference": None}
    validation = evaluate(
        args.net, None, list(models), args.validation_runs, args.out / "validation",
        seed=VALIDATION_BASE, controller_options=options, **common,
    )  # fmt: skip
    options[args.baseline] = baseline_options
    evaluation = evaluate(
        args.net, None, [*models, args.baseline], args.runs, args.out / "evaluation",
        seed=EVALUATION_SEED, controller_options=options, **common,
    )  # fmt: skip
    return rows_by_run(validation.rows), rows_by_run(evaluation.rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_model_arguments(parser)
    parser.add_argument("--runs", type=int, default=120, help="evaluation runs per model")
    parser.add_argument("--validation-runs", type=int, default=10)
    parser.add_argument("--baseline", default="lqf")
    parser.add_argument("--baseline-options", default="{}", help="its options, as JSON (a tuned row)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.validation_runs < SHOWN_VALIDATION:
        raise SystemExit(f"--validation-runs must be >= {SHOWN_VALIDATION}, got {args.validation_runs}")

    try:  # every argument is checked before anything runs
        baseline_options = json_object("--baseline-options", args.baseline_options)
    except ValueError as err:
        raise SystemExit(str(err)) from err
    if args.from_snapshots:
        args.benchmark = kept_from_snapshots(args.benchmark, args.out / "kept")
    models = kept_models(args.benchmark)
    try:
        checks, runs = validate_and_evaluate(args, models, baseline_options)
    except ValueError as err:  # e.g. an --out that holds another configuration's runs
        raise SystemExit(str(err)) from err
    baseline = runs[args.baseline]

    def score(name: str, count: int, rule: str) -> float:
        values = [float(checks[name][r]["delay"]) for r in range(count)]
        return statistics.mean(values) if rule == "mean" else statistics.median(values)

    def eval_mean(name: str) -> float:
        return statistics.mean(float(row["delay"]) for row in runs[name].values())

    lines = [
        f"# Model selection: {args.benchmark}",
        "",
        f"Evaluation: {args.runs} runs (seeds {EVALUATION_SEED}+); validation: {args.validation_runs} "
        f"runs (seeds {VALIDATION_BASE}+; the first {SHOWN_VALIDATION} are the training's checks); "
        f"baseline {args.baseline} {args.baseline_options}: {eval_mean(args.baseline):.1f} s/veh.",
        "",
        f"| model | validation, mean of {SHOWN_VALIDATION} | median of {SHOWN_VALIDATION} | "
        f"mean of {args.validation_runs} | median of {args.validation_runs} | eval delay | rings | "
        f"mean of the other runs | vs {args.baseline} |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in models:
        rows = runs[name].values()
        clean = [float(r["delay"]) for r in rows if float(r["deadlocked"]) == 0]
        ringed = sum(1 for r in rows if float(r["deadlocked"]) > 0)
        cells = [
            score(name, n, rule)
            for n in (SHOWN_VALIDATION, args.validation_runs)
            for rule in ("mean", "median")
        ]
        clean_mean = f"{statistics.mean(clean):.1f}" if clean else "-"
        scores = " | ".join(f"{c:.1f}" for c in cells)
        vs = paired_text(runs[name], baseline)
        lines.append(f"| {name} | {scores} | {eval_mean(name):.1f} | {ringed} | {clean_mean} | {vs} |")
    rules = {
        f"mean of {SHOWN_VALIDATION} (the benchmark's)": lambda n: score(n, SHOWN_VALIDATION, "mean"),
        f"median of {SHOWN_VALIDATION}": lambda n: score(n, SHOWN_VALIDATION, "median"),
        f"mean of {args.validation_runs}": lambda n: score(n, args.validation_runs, "mean"),
        f"median of {args.validation_runs}": lambda n: score(n, args.validation_runs, "median"),
        "lowest evaluation delay (a ceiling, not a rule)": eval_mean,
    }
    seeds = sorted({name.split("_ep")[0] for name in models})
    lines += [
        "",
        "| rule | " + " | ".join(f"{s}: kept, eval delay, vs {args.baseline}" for s in seeds) + " |",
    ]
    lines.append("|---|" + "---|" * len(seeds))
    for rule, key in rules.items():
        cells = []
        for seed in seeds:
            kept = min((n for n in models if n.startswith(f"{seed}_ep")), key=key)
            cells.append(f"{kept.split('_')[1]}, {eval_mean(kept):.1f}, {paired_text(runs[kept], baseline)}")
        lines.append(f"| {rule} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    write_text(args.out / "selection.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
