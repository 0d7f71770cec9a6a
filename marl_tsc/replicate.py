"""Replicate the paper's single-intersection study (Guo et al., ITSC 2019) in one command.

    python -m marl_tsc.replicate --out results/paper            # 3 x 200 episodes, 100 runs
    python -m marl_tsc.replicate --out results/quick --quick    # minutes -> seconds, for CI

1. Trains the Q-network on P1, P2 and P3 (Table II via ``--preset paper``), in parallel processes.
2. Fig. 4: learning curves of average queue and wait per training episode (``fig4_training.png``).
3. Table IV: each trained model tested on P1-P4, ``--runs`` episodes each, beside the paper's
   numbers (``table4.csv``).
4. Fig. 5: RL against the three benchmarks (fixed-time, gap-based actuated, time-loss-based
   delay_based) plus max-pressure, on the same seeds (``fig5_avg_queue.png``,
   ``fig5_avg_wait.png``), with RL's improvement over delay_based in the paper's form.
5. ``report.md``: tables, figures, versions, seeds, wall times and the choices the paper left open.

RL on pattern Pk in Fig. 5 is the model trained on Pk; on P4 (a test-only pattern) the model
trained on P1, whose demand P4's base rates repeat. Every evaluation episode of every controller
uses the SUMO seed ``100000 + run`` (common random numbers); training uses disjoint seeds.
"""

from __future__ import annotations

import argparse
import platform
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from marl_tsc import evaluate as ev
from marl_tsc.dqn import model_to_use
from marl_tsc.executor import ExecutorError, add_arguments, make_executor
from marl_tsc.files import write_csv, write_json, write_text
from marl_tsc.presets import load_preset
from marl_tsc.stats import paired

TRAIN_PATTERNS = ("P1", "P2", "P3")
TEST_PATTERNS = ("P1", "P2", "P3", "P4")
BENCHMARKS = ("fixed", "actuated", "delay_based", "max_pressure")
FIG5_MODEL = {"P1": "P1", "P2": "P2", "P3": "P3", "P4": "P1"}
# Table IV of the paper: (train, test) -> (average queue length, average wait time)
PAPER_TABLE_IV = {
    ("P1", "P1"): (0.72, 9.35),
    ("P1", "P2"): (1.13, 11.11),
    ("P1", "P3"): (1.42, 11.68),
    ("P1", "P4"): (0.56, 9.67),
    ("P2", "P1"): (0.71, 10.26),
    ("P2", "P2"): (0.91, 9.09),
    ("P2", "P3"): (1.04, 10.98),
    ("P2", "P4"): (0.61, 8.92),
    ("P3", "P1"): (0.67, 8.98),
    ("P3", "P2"): (0.96, 9.76),
    ("P3", "P3"): (1.17, 12.98),
    ("P3", "P4"): (0.66, 11.30),
}
PAPER_IMPROVEMENT = {"avg_queue": (27.0, 73.0), "avg_wait": (42.0, 79.0)}
QUICK = {"episodes": 3, "horizon": 300, "runs": 2, "batch_size": 16}  # learns from episode 1


def train_job(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: train one model; returns its log and whether any episode ran now."""
    from marl_tsc.dqn import DQNConfig, TrainConfig, load_checkpoint, train

    checkpoint = Path(job["checkpoint"])
    before = load_checkpoint(checkpoint)["counters"]["episode"] if checkpoint.exists() else 0
    config = TrainConfig(
        net="single",
        demand=job["pattern"],
        episodes=job["episodes"],
        seed=job["seed"],
        env_options=job["env_options"],
        dqn=DQNConfig(**job["dqn"]),
        checkpoint=checkpoint,
        validate_every=job.get("validate_every", 0),
        validation_runs=job.get("validation_runs", 5),
        tensorboard=Path(job["tensorboard"]),
        progress=job["progress"],
        progress_position=job["position"],
    )
    start = time.perf_counter()
    agent = train(config)
    write_csv(Path(job["log"]), agent.log)
    return {
        "pattern": job["pattern"],
        "log": agent.log,
        "trained_now": agent.episode - before,
        "wall_s": time.perf_counter() - start,
    }


def replicate(
    out: Path,
    preset: str = "paper",
    episodes: int | None = None,
    runs: int = 100,
    seed: int = 0,
    workers: int | None = None,
    quick: bool = False,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    compare: Sequence[Path] = (),
) -> dict[str, Any]:
    """Run the whole replication into ``out``; returns the numbers written to ``results.json``.

    ``compare``: output folders of sweeps over training seeds (``python -m marl_tsc.sweep
    experiments/sweeps/seeds_paper.toml`` and ``seeds_robust.toml``); the report then gains a
    section with the presets side by side over those seeds, with the paper's numbers."""
    started = time.perf_counter()
    out = Path(out)
    for sweep in compare:  # fail now, not after the replication has run
        for name in ("summary.csv", "over_seeds.csv", "sweep.json"):
            if not (Path(sweep) / name).is_file():
                raise FileNotFoundError(f"--compare {sweep}: no {name}; expected a sweep over training seeds")
    spec = load_preset(preset)
    env_options = dict(spec.env)
    episodes = episodes or spec.episodes
    if quick:
        episodes, runs = QUICK["episodes"], QUICK["runs"]
        env_options["horizon"] = QUICK["horizon"]
        spec = replace(spec, dqn=replace(spec.dqn, batch_size=QUICK["batch_size"]))
    jobs = [
        {
            "pattern": p,
            "episodes": episodes,
            "seed": seed,
            "env_options": env_options,
            "dqn": asdict(spec.dqn),
            "validate_every": spec.validate_every,
            "validation_runs": spec.validation_runs,
            "checkpoint": str(out / "models" / f"{p}.pt"),
            "tensorboard": str(out / "tensorboard" / p),
            "log": str(out / "training" / f"{p}.csv"),
            "progress": progress,
            "position": k,
        }
        for k, p in enumerate(TRAIN_PATTERNS)
    ]
    trained: dict[str, dict] = {}
    executor = make_executor(backend, min(workers or 3, len(jobs)), address)
    for outcome in executor.run(train_job, jobs):
        if outcome.error is not None:
            raise RuntimeError(f"training on {outcome.task['pattern']} failed: {outcome.error}")
        trained[outcome.result["pattern"]] = outcome.result
    train_wall = time.perf_counter() - started
    if any(t["trained_now"] for t in trained.values()) and (out / "eval").exists():
        shutil.rmtree(out / "eval")  # evaluations of older models must not be resumed

    controllers = [f"rl_{p}" for p in TRAIN_PATTERNS] + list(BENCHMARKS)
    options = {
        f"rl_{p}": {"controller": "dqn", "checkpoint": str(model_to_use(out / "models" / f"{p}.pt"))}
        for p in TRAIN_PATTERNS
    }
    evaluation = ev.evaluate(
        "single",
        TEST_PATTERNS,
        controllers,
        runs,
        out / "eval",
        workers=workers,
        reference="delay_based",
        env_options=env_options,
        controller_options=options,
        progress=progress,
        backend=backend,
        address=address,
    )
    if evaluation.failures:
        raise RuntimeError(
            f"{len(evaluation.failures)} evaluation episodes failed; see {out / 'eval' / 'report.md'}"
        )

    from marl_tsc.plots import box_plots, learning_curves

    files = {
        "fig4": learning_curves(
            {f"trained on {p}": trained[p]["log"] for p in TRAIN_PATTERNS},
            ["avg_queue", "avg_wait"],
            out / "fig4_training.png",
        )
    }
    table4 = table_iv(evaluation.summary)
    files["table4"] = write_csv(out / "table4.csv", table4)
    fig5_rows = fig5(evaluation.rows)
    fig5_controllers = ["RL", *BENCHMARKS]
    for metric in ("avg_queue", "avg_wait"):
        files[f"fig5_{metric}"] = box_plots(
            fig5_rows, metric, fig5_controllers, list(TEST_PATTERNS), out / f"fig5_{metric}.png"
        )
    improvement = [
        p for p in paired(fig5_rows, ["avg_queue", "avg_wait"], "delay_based") if p["controller"] == "RL"
    ]
    files["fig5_improvement"] = write_csv(out / "fig5_improvement.csv", improvement)
    wall = time.perf_counter() - started
    results = {
        "preset": spec.name,
        "episodes": episodes,
        "runs": runs,
        "seed": seed,
        "quick": quick,
        "env_options": env_options,
        "table4": table4,
        "improvement_vs_delay_based": improvement,
        "wall_s": {"training": train_wall, "evaluation": evaluation.wall_s, "total": wall},
        "versions": versions(),
    }
    files["results"] = write_json(out / "results.json", results)
    text = report(results, evaluation, trained)
    if compare:
        from marl_tsc.sweep import compare_sweeps

        text += (
            "\n\n## Presets side by side, over training seeds\n\n"
            f"From the sweeps {', '.join(str(c) for c in compare)} (mean over training seeds, best "
            "and worst seed; each sweep's own baselines; the paper's Table IV cell).\n\n"
            + compare_sweeps(compare)
        )
    files["report"] = write_text(out / "report.md", text)
    results["files"] = {k: str(v) for k, v in files.items()}
    return results


def table_iv(summary: list[dict]) -> list[dict]:
    """Rows (train, test) with our mean queue / wait and the paper's."""
    mean = {(s["controller"], s["demand"], s["metric"]): s for s in summary}
    rows = []
    for train_p in TRAIN_PATTERNS:
        for test_p in TEST_PATTERNS:
            q = mean[(f"rl_{train_p}", test_p, "avg_queue")]
            w = mean[(f"rl_{train_p}", test_p, "avg_wait")]
            paper_q, paper_w = PAPER_TABLE_IV[(train_p, test_p)]
            rows.append(
                {
                    "train": train_p,
                    "test": test_p,
                    "avg_queue": q["mean"],
                    "avg_queue_ci95": q["mean"] - q["ci95_low"],
                    "avg_wait": w["mean"],
                    "avg_wait_ci95": w["mean"] - w["ci95_low"],
                    "paper_avg_queue": paper_q,
                    "paper_avg_wait": paper_w,
                }
            )
    return rows


def fig5(rows: list[dict]) -> list[dict]:
    """Benchmarks' rows plus the matched RL model's rows relabelled ``RL``."""
    selected = []
    for row in rows:
        if row["controller"] in BENCHMARKS:
            selected.append(row)
        elif row["controller"] == f"rl_{FIG5_MODEL[row['demand']]}":
            selected.append({**row, "controller": "RL"})
    return selected


def versions() -> dict[str, str]:
    import numpy
    import torch

    from generators.netconvert import sumo_version

    return {
        "python": platform.python_version(),
        "sumo": sumo_version(),
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}",
    }


def report(results: dict, evaluation: ev.Evaluation, trained: dict[str, dict]) -> str:
    """The replication report, Markdown; every number is what this run measured."""
    runs, episodes = results["runs"], results["episodes"]
    lines = ["# Replication: Guo, Wang, Chan, Askary (ITSC 2019)", ""]
    if results["quick"]:
        lines += ["**Quick mode**: a smoke test with a tiny budget; the numbers below mean nothing.", ""]
    lines += [
        f"Preset `{results['preset']}`; {episodes} training episodes per pattern; {runs} evaluation runs per "
        f"controller and pattern; experiment seed {results['seed']}; env options `{results['env_options']}`.",
        "",
        f"Wall time: training {results['wall_s']['training']:.0f} s, "
        f"evaluation {results['wall_s']['evaluation']:.0f} s, "
        f"total {results['wall_s']['total']:.0f} s. Versions: `{results['versions']}`.",
        "",
        "## Fig. 4: training convergence",
        "",
        "![Fig. 4](fig4_training.png)",
        "",
        "| trained on | first episode queue / wait | last episode queue / wait | last episode final queue | "
        "last episode phase counts |",
        "|---|---|---|---|---|",
    ]
    for p in TRAIN_PATTERNS:
        log = trained[p]["log"]
        first, last = log[0], log[-1]
        counts = [last[f"action_{k}"] for k in range(8)]
        lines.append(
            f"| {p} | {first['avg_queue']:.2f} / {first['avg_wait']:.1f} | {last['avg_queue']:.2f} / "
            f"{last['avg_wait']:.1f} | {last['final_queue']:.0f} | {counts} |"
        )
    lines += [
        "",
        "A policy that holds one phase shows as one dominant phase count and a large final queue.",
        "",
    ]
    cells = {(r["train"], r["test"]): r for r in results["table4"]}
    header = ["| train \\ test | " + " | ".join(TEST_PATTERNS) + " |", "|---" * 5 + "|"]
    lines += [
        "## Table IV: generalisation",
        "",
        "Average queue length (vehicles per lane) / average wait time (s per vehicle). Ours: mean over "
        f"{runs} runs, 95% CI half-widths in brackets.",
        "",
        "**Ours**",
        "",
        *header,
    ]
    for train_p in TRAIN_PATTERNS:
        ours = [cells[(train_p, t)] for t in TEST_PATTERNS]
        row = [
            f"{c['avg_queue']:.2f} (±{c['avg_queue_ci95']:.2f}) / "
            f"{c['avg_wait']:.2f} (±{c['avg_wait_ci95']:.2f})"
            for c in ours
        ]
        lines.append(f"| {train_p} | " + " | ".join(row) + " |")
    lines += ["", "**Paper**", "", *header]
    for train_p in TRAIN_PATTERNS:
        paper = [cells[(train_p, t)] for t in TEST_PATTERNS]
        row = [f"{c['paper_avg_queue']:.2f} / {c['paper_avg_wait']:.2f}" for c in paper]
        lines.append(f"| {train_p} | " + " | ".join(row) + " |")
    lines += [
        "",
        "## Fig. 5: RL against the benchmarks",
        "",
        "![Fig. 5 queue](fig5_avg_queue.png)",
        "",
        "![Fig. 5 wait](fig5_avg_wait.png)",
        "",
        "Mean [95% CI] per controller and pattern (RL on P4: the model trained on P1):",
        "",
    ]
    fig5_summary = [s for s in evaluation.summary if s["controller"] in BENCHMARKS]
    rl_summary = [
        {**s, "controller": "RL"}
        for s in evaluation.summary
        if s["controller"] == f"rl_{FIG5_MODEL[s['demand']]}"
    ]
    for metric in ("avg_queue", "avg_wait", "time_loss"):
        lines += [
            f"**{metric}**",
            "",
            ev.summary_table(rl_summary + fig5_summary, ["RL", *BENCHMARKS], list(TEST_PATTERNS), metric),
            "",
        ]
    lines += [
        "Improvement of RL over the time-loss-based benchmark (delay_based), paired on seeds, "
        "100 x (delay_based - RL) / delay_based:",
        "",
        "| pattern | queue: ours [95% CI of the difference, veh] | wait: ours [95% CI, s] |",
        "|---|---|---|",
    ]
    by = {(p["demand"], p["metric"]): p for p in results["improvement_vs_delay_based"]}
    for p in TEST_PATTERNS:
        q, w = by[(p, "avg_queue")], by[(p, "avg_wait")]
        lines.append(
            f"| {p} | {q['improvement_pct']:.1f}% [{q['ci95_low']:.2f}, {q['ci95_high']:.2f}] | "
            f"{w['improvement_pct']:.1f}% [{w['ci95_low']:.2f}, {w['ci95_high']:.2f}] |"
        )
    lo_q, hi_q = PAPER_IMPROVEMENT["avg_queue"]
    lo_w, hi_w = PAPER_IMPROVEMENT["avg_wait"]
    lines += ["", f"The paper states {lo_q:.0f}-{hi_q:.0f}% (queue) and {lo_w:.0f}-{hi_w:.0f}% (wait).", ""]
    better = [
        p
        for p in TEST_PATTERNS
        if by[(p, "avg_queue")]["ci95_high"] < 0 and by[(p, "avg_wait")]["ci95_high"] < 0
    ]
    worse = [
        p
        for p in TEST_PATTERNS
        if by[(p, "avg_queue")]["ci95_low"] > 0 or by[(p, "avg_wait")]["ci95_low"] > 0
    ]
    lines += [
        "## What this run shows",
        "",
        f"- RL is significantly better than delay_based on both queue and wait in: {better or 'none'}.",
        f"- RL is significantly worse than delay_based on queue or wait in: {worse or 'none'}.",
        "- See docs/replication.md for the choices the paper left open and a discussion of the differences.",
        "",
    ]
    lines += [
        "## Choices the paper left open",
        "",
        "| choice | ours |",
        "|---|---|",
        "| Q-network (Fig. 3 unavailable) | MLP 12 -> 64 -> 64 -> 8, ReLU |",
        "| epsilon schedule | exponential in decision steps, 0.9 -> 0.05, time constant `eps_decay` |",
        "| learning start | first update once the replay holds one minibatch; one update per decision |",
        "| network size / lane layout | 150 m arms, 3 lanes: through+right, through, left |",
        "| fixed-time cycle | Webster, clipped to [30, 120] s, 4 phases with leading lefts, min green 5 s |",
        "| benchmark min / max green | 5 s / 60 s; actuated max-gap 5 s; delay_based minTimeloss 1 s |",
        "| metrics | queue: halting vehicles per incoming lane per second; "
        "wait: halting veh-s per vehicle entered |",
        "| teleports | disabled |",
        "",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m marl_tsc.replicate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="output folder")
    parser.add_argument("--preset", default="paper", help="preset name or .toml path (default: paper)")
    parser.add_argument(
        "--episodes", type=int, default=None, help="training episodes (default: the preset's)"
    )
    parser.add_argument("--runs", type=int, default=100, help="evaluation runs per controller and pattern")
    parser.add_argument("--seed", type=int, default=0, help="experiment seed")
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
            args.seed,
            args.workers,
            args.quick,
            not args.no_progress,
            args.backend,
            args.address,
            args.compare,
        )
    except (ValueError, FileNotFoundError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print("\nTable IV (ours / paper), queue / wait:")
    for r in results["table4"]:
        print(
            f"  train {r['train']} test {r['test']}: {r['avg_queue']:.2f} / {r['avg_wait']:.2f}   "
            f"paper {r['paper_avg_queue']:.2f} / {r['paper_avg_wait']:.2f}"
        )
    print("RL vs delay_based improvement (queue %, wait %):")
    by = {(p["demand"], p["metric"]): p["improvement_pct"] for p in results["improvement_vs_delay_based"]}
    for p in TEST_PATTERNS:
        print(f"  {p}: {by[(p, 'avg_queue')]:.1f}%, {by[(p, 'avg_wait')]:.1f}%")
    print(f"report: {results['files']['report']} ({results['wall_s']['total']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
