"""Replicate the paper's single-intersection study (Guo et al., ITSC 2019) in one command.

    python -m marl_tsc.replicate --out results/paper            # 3 patterns x 5 seeds x 200 episodes
    python -m marl_tsc.replicate --out results/paper1 --seeds 0 # train once, as the paper did
    python -m marl_tsc.replicate --out results/quick --quick    # minutes -> seconds, for CI

1. Trains the Q-network on P1, P2 and P3 (Table II via ``--preset paper``), once per training
   seed (``--seeds``, default 0-4), in parallel processes.
2. Fig. 4: learning curves of average queue and wait per training episode, mean over seeds with
   the best-to-worst band (``fig4_training.png``).
3. Table IV: each trained model tested on P1-P4, ``--runs`` episodes each; per cell the mean over
   training seeds with the best and worst seed, beside the paper's numbers (``table4.csv``;
   every model's own row in ``table4_by_seed.csv``).
4. Fig. 5: RL against the three benchmarks (fixed-time, gap-based actuated, time-loss-based
   delay_based) plus max-pressure and longest-queue-first, on the same seeds
   (``fig5_avg_queue.png``, ``fig5_avg_wait.png``), with each seed's improvement over
   delay_based in the paper's form (``fig5_improvement.csv``) and paired comparisons against
   every benchmark (``rl_vs_benchmarks.csv``).
5. ``report.md``: tables, figures, versions, seeds, wall times and the choices the paper left open.

RL on pattern Pk in Fig. 5 is the model trained on Pk; on P4 (a test-only pattern) the model
trained on P1, whose demand P4's base rates repeat. Every evaluation episode of every controller
uses the SUMO seed ``100000 + run`` (common random numbers); training uses disjoint seeds.
The paper itself (tables, patterns, benchmarks) is :mod:`marl_tsc.paper`; the report
:mod:`marl_tsc.paper_report`; training and evaluation the one pipeline, :mod:`marl_tsc.pipeline`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from marl_tsc import paper
from marl_tsc.executor import ExecutorError, add_arguments, check_count
from marl_tsc.files import output_folder, write_csv, write_json, write_text
from marl_tsc.locks import releasing
from marl_tsc.paper import BENCHMARKS, TEST_PATTERNS, TRAIN_PATTERNS, TRAIN_SEEDS, model_label, model_name
from marl_tsc.paper_report import compare_sweeps, report, versions
from marl_tsc.pipeline import EvaluationPlan, ModelJob, run_study, training_config
from marl_tsc.plots import box_plots, learning_curves
from marl_tsc.presets import load_preset
from marl_tsc.signals import as_command
from marl_tsc.stats import paired

QUICK = {"episodes": 3, "horizon": 300, "runs": 2, "batch_size": 16, "seeds": 2}  # learns from episode 1


@releasing
def replicate(
    out: Path,
    preset: str = "paper",
    episodes: int | None = None,
    runs: int = 100,
    seeds: Sequence[int] = TRAIN_SEEDS,
    workers: int | None = None,
    quick: bool = False,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    compare: Sequence[Path] = (),
) -> dict[str, Any]:
    """Run the whole replication into ``out``; returns the numbers written to ``results.json``.

    ``seeds``: training seeds; each pattern is trained once per seed and every table reports
    the mean over seeds with the best and worst seed. ``compare``: output folders of sweeps over
    training seeds (``python -m marl_tsc.sweep experiments/sweeps/seeds_paper.toml`` and
    ``seeds_robust.toml``); the report then gains a section with those presets side by side."""
    if episodes is not None:
        check_count("--episodes", episodes, 1)
    check_count("--runs", runs, 1)
    if workers is not None:
        check_count("--workers", workers, 1)
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds {seeds}: expected one or more training seeds >= 0")
    for sweep in compare:  # fail now, not after the replication has run
        for name in ("summary.csv", "over_seeds.csv", "sweep.json"):
            if not (Path(sweep) / name).is_file():
                raise FileNotFoundError(f"--compare {sweep}: no {name}; expected a sweep over training seeds")
    spec = load_preset(preset)
    out = output_folder(out)  # every argument checked: lock the folder, then work
    env_options = dict(spec.env)
    episodes = spec.episodes if episodes is None else episodes
    if quick:
        episodes, runs, seeds = QUICK["episodes"], QUICK["runs"], seeds[: QUICK["seeds"]]
        env_options["horizon"] = QUICK["horizon"]
        spec = replace(spec, dqn=replace(spec.dqn, batch_size=QUICK["batch_size"]))
    trained_on = paper.models(seeds)  # label -> (pattern, seed)
    jobs = [
        ModelJob(
            label,
            training_config(
                spec,
                "single",
                p,
                s,
                out / "models" / f"{model_name(p, s)}.pt",
                episodes=episodes,
                env_options=env_options,
                tensorboard=out / "tensorboard" / model_name(p, s),
                progress=progress,
                progress_position=k,
            ),
            out / "training" / f"{model_name(p, s)}.csv",
        )
        for k, (label, (p, s)) in enumerate(trained_on.items())
    ]
    evaluation_plan = EvaluationPlan(
        "single", TEST_PATTERNS, (*trained_on, *BENCHMARKS), runs, out / "eval", reference="delay_based"
    )
    study = run_study(
        jobs,
        [evaluation_plan],
        env_options=env_options,
        workers=workers,
        train_workers=workers or 3,
        backend=backend,
        address=address,
        progress=progress,
    )
    evaluation = study.evaluations[0]
    logs = {label: model.log for label, model in study.trained.items()}

    files = {
        "fig4": learning_curves(
            {f"trained on {p}": [logs[model_label(p, s)] for s in seeds] for p in TRAIN_PATTERNS},
            ["avg_queue", "avg_wait"],
            out / "fig4_training.png",
        )
    }
    by_seed = paper.table_iv_by_seed(evaluation.summary, seeds)
    table4 = paper.table_iv(by_seed)
    files["table4"] = write_csv(out / "table4.csv", table4)
    files["table4_by_seed"] = write_csv(out / "table4_by_seed.csv", by_seed)
    fig5_rows = paper.fig5(evaluation.rows, trained_on)
    for metric in ("avg_queue", "avg_wait"):
        files[f"fig5_{metric}"] = box_plots(
            [{**r, "controller": "dqn"} if r["controller"] not in BENCHMARKS else r for r in fig5_rows],
            metric,
            ["dqn", *BENCHMARKS],
            list(TEST_PATTERNS),
            out / f"fig5_{metric}.png",
        )
    against = {
        b: [p for p in paired(fig5_rows, ["avg_queue", "avg_wait"], b) if p["controller"] not in BENCHMARKS]
        for b in BENCHMARKS
    }
    improvement = against["delay_based"]
    files["fig5_improvement"] = write_csv(out / "fig5_improvement.csv", improvement)
    files["rl_vs_benchmarks"] = write_csv(
        out / "rl_vs_benchmarks.csv", [row for rows in against.values() for row in rows]
    )
    results = {
        "preset": spec.name,
        "episodes": episodes,
        "runs": runs,
        "seeds": seeds,
        "quick": quick,
        "env_options": env_options,
        "dqn": asdict(spec.dqn),
        "table4": table4,
        "table4_by_seed": by_seed,
        "improvement_vs_delay_based": improvement,
        "rl_vs_benchmarks": paper.beats_benchmarks(against),
        "generalisation": paper.generalisation(evaluation.rows, trained_on),
        "fig5_means": paper.fig5_means(evaluation.summary, seeds),
        "wall_s": study.wall_s,
        "profile": study.profile,
        "versions": versions(),
    }
    files["results"] = write_json(out / "results.json", results)
    text = report(results, logs)
    if compare:
        text += (
            "\n\n## Presets side by side, over training seeds\n\n"
            f"From the sweeps {', '.join(str(c) for c in compare)} (mean over training seeds, best "
            "and worst seed; each sweep's own baselines; the paper's Table IV cell).\n\n"
            + compare_sweeps(compare)
        )
    files["report"] = write_text(out / "report.md", text)
    results["files"] = {k: str(v) for k, v in files.items()}
    return results


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc replicate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="output folder")
    parser.add_argument("--preset", default="paper", help="preset name or .toml path (default: paper)")
    parser.add_argument(
        "--episodes", type=int, default=None, help="training episodes (default: the preset's)"
    )
    parser.add_argument("--runs", type=int, default=100, help="evaluation runs per controller and pattern")
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=list(TRAIN_SEEDS),
        help=f"training seeds, one model per pattern and seed (default: {' '.join(map(str, TRAIN_SEEDS))}; "
        "--seeds 0 trains once, as the paper did)",
    )
    add_arguments(parser)
    parser.add_argument("--quick", action="store_true", help=f"tiny budget for a smoke test: {QUICK}")
    parser.add_argument(
        "--compare",
        nargs="+",
        type=Path,
        default=[],
        metavar="SWEEP",
        help="sweep folders over training seeds to set side by side in the report (e.g. "
        "results/seeds_paper results/seeds_robust)",
    )
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        results = replicate(
            args.out,
            args.preset,
            args.episodes,
            args.runs,
            args.seeds,
            args.workers,
            args.quick,
            not args.no_progress,
            args.backend,
            args.address,
            args.compare,
        )
    except (ValueError, OSError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print("\nTable IV (ours: mean over training seeds / paper), queue / wait:")
    for r in results["table4"]:
        print(
            f"  train {r['train']} test {r['test']}: {r['avg_queue']:.2f} / {r['avg_wait']:.2f}   "
            f"paper {r['paper_avg_queue']:.2f} / {r['paper_avg_wait']:.2f}"
        )
    print("RL vs each benchmark: seeds better on queue and wait (of all seeds), per pattern:")
    for r in results["rl_vs_benchmarks"]:
        print(
            f"  {r['demand']} vs {r['benchmark']}: {r['better']}/{r['seeds']}, "
            f"queue {r['avg_queue_pct']:.1f}%"
        )
    print(f"report: {results['files']['report']} ({results['wall_s']['total']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(as_command(main))
