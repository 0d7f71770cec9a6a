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
from marl_tsc.stats import describe, paired
from marl_tsc.sweep import GRIDLOCK_QUEUE

TRAIN_PATTERNS = ("P1", "P2", "P3")
TEST_PATTERNS = ("P1", "P2", "P3", "P4")
BENCHMARKS = ("fixed", "actuated", "delay_based", "max_pressure", "lqf")
TRAIN_SEEDS = (0, 1, 2, 3, 4)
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
QUICK = {"episodes": 3, "horizon": 300, "runs": 2, "batch_size": 16, "seeds": 2}  # learns from episode 1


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
        "train_seed": job["train_seed"],
        "log": agent.log,
        "trained_now": agent.episode - before,
        "wall_s": time.perf_counter() - start,
    }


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
    started = time.perf_counter()
    out = Path(out)
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds {seeds}: expected one or more training seeds >= 0")
    for sweep in compare:  # fail now, not after the replication has run
        for name in ("summary.csv", "over_seeds.csv", "sweep.json"):
            if not (Path(sweep) / name).is_file():
                raise FileNotFoundError(f"--compare {sweep}: no {name}; expected a sweep over training seeds")
    spec = load_preset(preset)
    env_options = dict(spec.env)
    episodes = episodes or spec.episodes
    if quick:
        episodes, runs, seeds = QUICK["episodes"], QUICK["runs"], seeds[: QUICK["seeds"]]
        env_options["horizon"] = QUICK["horizon"]
        spec = replace(spec, dqn=replace(spec.dqn, batch_size=QUICK["batch_size"]))
    models = [(p, s) for s in seeds for p in TRAIN_PATTERNS]
    jobs = [
        {
            "pattern": p,
            "train_seed": s,
            "episodes": episodes,
            "seed": s,
            "env_options": env_options,
            "dqn": asdict(spec.dqn),
            "validate_every": spec.validate_every,
            "validation_runs": spec.validation_runs,
            "checkpoint": str(out / "models" / f"{model_name(p, s)}.pt"),
            "tensorboard": str(out / "tensorboard" / model_name(p, s)),
            "log": str(out / "training" / f"{model_name(p, s)}.csv"),
            "progress": progress,
            "position": k,
        }
        for k, (p, s) in enumerate(models)
    ]
    trained: dict[tuple[str, int], dict] = {}
    executor = make_executor(backend, min(workers or 3, len(jobs)), address)
    for outcome in executor.run(train_job, jobs):
        if outcome.error is not None:
            task = outcome.task
            raise RuntimeError(
                f"training on {task['pattern']} seed {task['train_seed']} failed: {outcome.error}"
            )
        trained[(outcome.result["pattern"], outcome.result["train_seed"])] = outcome.result
    train_wall = time.perf_counter() - started
    if any(t["trained_now"] for t in trained.values()) and (out / "eval").exists():
        shutil.rmtree(out / "eval")  # evaluations of older models must not be resumed

    options = {
        f"rl_{model_name(p, s)}": {
            "controller": "dqn",
            "checkpoint": str(model_to_use(out / "models" / f"{model_name(p, s)}.pt")),
        }
        for p, s in models
    }
    evaluation = ev.evaluate(
        "single",
        TEST_PATTERNS,
        [*options, *BENCHMARKS],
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
            {f"trained on {p}": [trained[(p, s)]["log"] for s in seeds] for p in TRAIN_PATTERNS},
            ["avg_queue", "avg_wait"],
            out / "fig4_training.png",
        )
    }
    by_seed = table_iv_by_seed(evaluation.summary, seeds)
    table4 = table_iv(by_seed)
    files["table4"] = write_csv(out / "table4.csv", table4)
    files["table4_by_seed"] = write_csv(out / "table4_by_seed.csv", by_seed)
    fig5_rows = fig5(evaluation.rows)
    for metric in ("avg_queue", "avg_wait"):
        files[f"fig5_{metric}"] = box_plots(
            [{**r, "controller": "RL"} if r["controller"].startswith("RL_s") else r for r in fig5_rows],
            metric,
            ["RL", *BENCHMARKS],
            list(TEST_PATTERNS),
            out / f"fig5_{metric}.png",
        )
    against = {
        b: [p for p in paired(fig5_rows, ["avg_queue", "avg_wait"], b) if p["controller"].startswith("RL_s")]
        for b in BENCHMARKS
    }
    improvement = against["delay_based"]
    files["fig5_improvement"] = write_csv(out / "fig5_improvement.csv", improvement)
    files["rl_vs_benchmarks"] = write_csv(
        out / "rl_vs_benchmarks.csv", [row for rows in against.values() for row in rows]
    )
    wall = time.perf_counter() - started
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
        "rl_vs_benchmarks": beats_benchmarks(against),
        "generalisation": generalisation(evaluation.rows),
        "fig5_means": fig5_means(evaluation.summary, seeds),
        "wall_s": {"training": train_wall, "evaluation": evaluation.wall_s, "total": wall},
        "versions": versions(),
    }
    files["results"] = write_json(out / "results.json", results)
    text = report(results, trained)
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


def model_name(pattern: str, seed: int) -> str:
    """File stem of the model trained on ``pattern`` with training seed ``seed``: ``P1_s0``."""
    return f"{pattern}_s{seed}"


def table_iv_by_seed(summary: list[dict], seeds: Sequence[int]) -> list[dict]:
    """Rows (train, test, seed): that model's mean queue / wait over the evaluation runs."""
    mean = {(s["controller"], s["demand"], s["metric"]): s["mean"] for s in summary}
    return [
        {
            "train": train_p,
            "test": test_p,
            "seed": seed,
            "avg_queue": mean[(f"rl_{model_name(train_p, seed)}", test_p, "avg_queue")],
            "avg_wait": mean[(f"rl_{model_name(train_p, seed)}", test_p, "avg_wait")],
        }
        for train_p in TRAIN_PATTERNS
        for test_p in TEST_PATTERNS
        for seed in seeds
    ]


def table_iv(by_seed: list[dict]) -> list[dict]:
    """Rows (train, test): over training seeds, the mean, best, worst and 95% CI half-width
    (NaN with one seed) of the per-seed means, gridlocked seeds, and the paper's numbers."""
    rows = []
    for train_p in TRAIN_PATTERNS:
        for test_p in TEST_PATTERNS:
            cell = [r for r in by_seed if (r["train"], r["test"]) == (train_p, test_p)]
            row: dict[str, Any] = {"train": train_p, "test": test_p, "seeds": len(cell)}
            for metric in ("avg_queue", "avg_wait"):
                stats = describe([r[metric] for r in cell])
                row |= {
                    metric: stats["mean"],
                    f"{metric}_ci95": stats["mean"] - stats["ci95_low"],
                    f"{metric}_best": stats["min"],
                    f"{metric}_worst": stats["max"],
                }
            row["gridlocked_seeds"] = sum(r["avg_queue"] > GRIDLOCK_QUEUE for r in cell)
            row["paper_avg_queue"], row["paper_avg_wait"] = PAPER_TABLE_IV[(train_p, test_p)]
            rows.append(row)
    return rows


def fig5(rows: list[dict]) -> list[dict]:
    """Benchmarks' rows plus, per training seed, the matched RL model's rows as ``RL_s{seed}``."""
    selected = []
    for row in rows:
        if row["controller"] in BENCHMARKS:
            selected.append(row)
            continue
        pattern, _, seed = row["controller"].removeprefix("rl_").partition("_s")
        if pattern == FIG5_MODEL[row["demand"]]:
            selected.append({**row, "controller": f"RL_s{seed}"})
    return selected


def fig5_means(summary: list[dict], seeds: Sequence[int]) -> list[dict]:
    """Per pattern and metric: RL (matched model) mean over seeds [best, worst seed] and each
    benchmark's mean with its 95% CI over the evaluation runs."""
    cell = {(s["controller"], s["demand"], s["metric"]): s for s in summary}
    out = []
    for metric in ("avg_queue", "avg_wait", "time_loss"):
        for demand in TEST_PATTERNS:
            per_seed = [
                cell[(f"rl_{model_name(FIG5_MODEL[demand], s)}", demand, metric)]["mean"] for s in seeds
            ]
            out.append(
                {
                    "metric": metric,
                    "demand": demand,
                    "controller": "RL",
                    "mean": sum(per_seed) / len(per_seed),
                    "low": min(per_seed),
                    "high": max(per_seed),
                }
            )
            for b in BENCHMARKS:
                s = cell[(b, demand, metric)]
                out.append(
                    {"metric": metric, "demand": demand, "controller": b, "mean": s["mean"]}
                    | {"low": s["ci95_low"], "high": s["ci95_high"]}
                )
    return out


def seeds_verdict(pairs: list[dict]) -> dict[str, Any]:
    """Over the models in ``pairs`` (rows of :func:`~marl_tsc.stats.paired` for one pattern and
    one reference): how many are significantly lower on both queue and wait (paired 95% CI below
    0), how many significantly higher on either, and the mean, lowest and highest improvement
    (percent of the reference's mean)."""
    cell = {(r["controller"], r["metric"]): r for r in pairs}
    models = sorted({c for c, _ in cell})
    better = [m for m in models if all(cell[(m, k)]["ci95_high"] < 0 for k in ("avg_queue", "avg_wait"))]
    worse = [m for m in models if any(cell[(m, k)]["ci95_low"] > 0 for k in ("avg_queue", "avg_wait"))]
    row: dict[str, Any] = {"seeds": len(models), "better": len(better), "worse": len(worse)}
    for metric in ("avg_queue", "avg_wait"):
        pct = [cell[(m, metric)]["improvement_pct"] for m in models]
        row |= {f"{metric}_pct": sum(pct) / len(pct), f"{metric}_pct_min": min(pct)}
        row[f"{metric}_pct_max"] = max(pct)
    return row


def beats_benchmarks(against: dict[str, list[dict]]) -> list[dict]:
    """Per benchmark and pattern, :func:`seeds_verdict` of the matched RL models (Fig. 5's)."""
    return [
        {"benchmark": b, "demand": d} | seeds_verdict([r for r in rows if r["demand"] == d])
        for b, rows in against.items()
        for d in TEST_PATTERNS
    ]


def generalisation(rows: list[dict], reference: str = "max_pressure") -> list[dict]:
    """Per (train, test) pattern, :func:`seeds_verdict` of the models trained on ``train``
    (one per seed) against ``reference`` on ``test``: the paper's Table IV question, paired."""
    pairs = [
        p for p in paired(rows, ["avg_queue", "avg_wait"], reference) if p["controller"].startswith("rl_")
    ]
    return [
        {"train": t, "test": d, "reference": reference}
        | seeds_verdict([p for p in pairs if p["demand"] == d and p["controller"].startswith(f"rl_{t}_s")])
        for t in TRAIN_PATTERNS
        for d in TEST_PATTERNS
    ]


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


def report(results: dict, trained: dict[tuple[str, int], dict]) -> str:
    """The replication report, Markdown; every number is what this run measured."""
    runs, episodes, seeds = results["runs"], results["episodes"], results["seeds"]
    many = len(seeds) > 1
    lines = ["# Replication: Guo, Wang, Chan, Askary (ITSC 2019)", ""]
    if results["quick"]:
        lines += ["**Quick mode**: a smoke test with a tiny budget; the numbers below mean nothing.", ""]
    lines += [
        f"Preset `{results['preset']}`; {episodes} training episodes per pattern and training seed; "
        f"training seeds {seeds}; {runs} evaluation runs per model, benchmark and pattern (SUMO seeds "
        f"100000+, the same for every controller); env options `{results['env_options']}`.",
        "",
        f"Wall time: training {results['wall_s']['training']:.0f} s, "
        f"evaluation {results['wall_s']['evaluation']:.0f} s, "
        f"total {results['wall_s']['total']:.0f} s. Versions: `{results['versions']}`.",
        "",
        "## Fig. 4: training convergence",
        "",
        "![Fig. 4](fig4_training.png)",
        "",
        ("Mean over training seeds, shaded from the best to the worst seed." if many else ""),
        "",
        "| trained on | seed | first episode queue / wait | last episode queue / wait | "
        "last episode final queue | last episode phase counts |",
        "|---|---|---|---|---|---|",
    ]
    for p in TRAIN_PATTERNS:
        for s in seeds:
            log = trained[(p, s)]["log"]
            first, last = log[0], log[-1]
            counts = [last[f"action_{k}"] for k in range(8)]
            lines.append(
                f"| {p} | {s} | {first['avg_queue']:.2f} / {first['avg_wait']:.1f} | "
                f"{last['avg_queue']:.2f} / "
                f"{last['avg_wait']:.1f} | {last['final_queue']:.0f} | {counts} |"
            )
    lines += [
        "",
        "A policy that holds one phase shows as one dominant phase count and a large final queue.",
        "",
    ]
    cells = {(r["train"], r["test"]): r for r in results["table4"]}
    header = ["| train \\ test | " + " | ".join(TEST_PATTERNS) + " |", "|---" * 5 + "|"]
    spread = (
        f"mean over the {len(seeds)} training seeds of each model's mean over {runs} runs, best and "
        "worst seed in brackets"
        if many
        else f"mean over {runs} runs, 95% CI half-widths in brackets"
    )
    lines += [
        "## Table IV: generalisation",
        "",
        f"Average queue length (vehicles per lane) / average wait time (s per vehicle). Ours: {spread}.",
        "",
        "**Ours**",
        "",
        *header,
    ]
    for train_p in TRAIN_PATTERNS:
        row = [_cell(cells[(train_p, t)], many) for t in TEST_PATTERNS]
        lines.append(f"| {train_p} | " + " | ".join(row) + " |")
    lines += ["", "**Paper**", "", *header]
    for train_p in TRAIN_PATTERNS:
        paper = [cells[(train_p, t)] for t in TEST_PATTERNS]
        row = [f"{c['paper_avg_queue']:.2f} / {c['paper_avg_wait']:.2f}" for c in paper]
        lines.append(f"| {train_p} | " + " | ".join(row) + " |")
    gridlocked = [
        f"{c['train']}->{c['test']}: {c['gridlocked_seeds']}"
        for c in results["table4"]
        if c["gridlocked_seeds"]
    ]
    lines += [
        "",
        f"Gridlocked seeds (mean queue > {GRIDLOCK_QUEUE:g} veh/lane): {', '.join(gridlocked) or 'none'}.",
        "",
        "## Fig. 5: RL against the benchmarks",
        "",
        "![Fig. 5 queue](fig5_avg_queue.png)",
        "",
        "![Fig. 5 wait](fig5_avg_wait.png)",
        "",
        "RL on pattern Pk is the model trained on Pk (on P4: trained on P1)"
        + (", every training seed's runs in one box" if many else "")
        + ". Means per controller and pattern; RL: "
        + ("mean over seeds [best, worst seed]" if many else "[95% CI]")
        + ", benchmarks: [95% CI over runs]:",
        "",
    ]
    means = {(m["controller"], m["demand"], m["metric"]): m for m in results["fig5_means"]}
    for metric in ("avg_queue", "avg_wait", "time_loss"):
        lines += [f"**{metric}**", "", "| controller | " + " | ".join(TEST_PATTERNS) + " |"]
        lines.append("|---" * (len(TEST_PATTERNS) + 1) + "|")
        for c in ["RL", *BENCHMARKS]:
            values = [means[(c, d, metric)] for d in TEST_PATTERNS]
            lines.append(
                f"| {c} | "
                + " | ".join(f"{v['mean']:.2f} [{v['low']:.2f}, {v['high']:.2f}]" for v in values)
                + " |"
            )
        lines.append("")
    lines += [
        "Improvement of RL over the time-loss-based benchmark (delay_based), paired on seeds, "
        "100 x (delay_based - RL) / delay_based, per training seed:",
        "",
        "| pattern | seed | queue: ours [95% CI of the difference, veh] | wait: ours [95% CI, s] |",
        "|---|---|---|---|",
    ]
    by = {(p["controller"], p["demand"], p["metric"]): p for p in results["improvement_vs_delay_based"]}
    for p in TEST_PATTERNS:
        for s in seeds:
            q, w = by[(f"RL_s{s}", p, "avg_queue")], by[(f"RL_s{s}", p, "avg_wait")]
            lines.append(
                f"| {p} | {s} | {q['improvement_pct']:.1f}% [{q['ci95_low']:.2f}, {q['ci95_high']:.2f}] | "
                f"{w['improvement_pct']:.1f}% [{w['ci95_low']:.2f}, {w['ci95_high']:.2f}] |"
            )
    lo_q, hi_q = PAPER_IMPROVEMENT["avg_queue"]
    lo_w, hi_w = PAPER_IMPROVEMENT["avg_wait"]
    lines += [
        "",
        f"The paper states {lo_q:.0f}-{hi_q:.0f}% (queue) and {lo_w:.0f}-{hi_w:.0f}% (wait).",
        "",
        "## RL against every benchmark, over training seeds",
        "",
        f"Per pattern, the training seeds (of {len(seeds)}) whose matched model is significantly lower than "
        "the benchmark on both queue and wait (paired 95% CI of the difference below 0), and those "
        "significantly higher on either; improvement in percent of the benchmark's mean, mean over "
        "seeds [lowest, highest].",
        "",
        "| benchmark | pattern | better on both | worse on either | queue improvement | wait improvement |",
        "|---|---|---|---|---|---|",
    ]
    for r in results["rl_vs_benchmarks"]:
        lines.append(
            f"| {r['benchmark']} | {r['demand']} | {r['better']} | {r['worse']} | "
            f"{r['avg_queue_pct']:.1f}% [{r['avg_queue_pct_min']:.1f}, {r['avg_queue_pct_max']:.1f}] | "
            f"{r['avg_wait_pct']:.1f}% [{r['avg_wait_pct_min']:.1f}, {r['avg_wait_pct_max']:.1f}] |"
        )
    lines += [
        "",
        "## Generalisation against max-pressure, over training seeds",
        "",
        "Each model trained on the row's pattern, paired with max-pressure on the column's pattern: "
        "seeds significantly better on both queue and wait / seeds (significantly worse on either), "
        "queue improvement mean over seeds [lowest, highest].",
        "",
        *header,
    ]
    gen = {(r["train"], r["test"]): r for r in results["generalisation"]}
    for train_p in TRAIN_PATTERNS:
        row = [
            f"{g['better']}/{g['seeds']} ({g['worse']} worse), {g['avg_queue_pct']:.1f}% "
            f"[{g['avg_queue_pct_min']:.1f}, {g['avg_queue_pct_max']:.1f}]"
            for g in (gen[(train_p, t)] for t in TEST_PATTERNS)
        ]
        lines.append(f"| {train_p} | " + " | ".join(row) + " |")
    everywhere = [
        p
        for p in TEST_PATTERNS
        if all(r["better"] == r["seeds"] for r in results["rl_vs_benchmarks"] if r["demand"] == p)
    ]
    general = [
        f"{g['train']}->{g['test']}"
        for g in results["generalisation"]
        if g["train"] != g["test"] and g["better"] == g["seeds"]
    ]
    lines += [
        "",
        "## What this run shows",
        "",
        "- Patterns where every seed's RL beats every benchmark on both queue and wait: "
        f"{everywhere or 'none'}.",
        "- Train -> test pairs (test != train) where every seed's model beats max-pressure on both: "
        f"{general or 'none'}.",
        "- See docs/replication.md for the choices the paper left open and a discussion of the differences.",
        "",
    ]
    lines += [
        "## Choices the paper left open",
        "",
        "| choice | ours |",
        "|---|---|",
        f"| Q-network (Fig. 3 unavailable) | {q_network(results['dqn'])} |",
        "| epsilon schedule | exponential in decision steps, 0.9 -> 0.05, time constant `eps_decay` |",
        "| learning start | first update once the replay holds one minibatch; one update per decision |",
        "| network size / lane layout | 150 m arms, 3 lanes: through+right, through, left |",
        "| fixed-time cycle | Webster, clipped to [30, 120] s, 4 phases with leading lefts, min green 5 s |",
        "| benchmark min / max green | 5 s / 60 s; actuated max-gap 5 s; delay_based minTimeloss 1 s |",
        "| metrics | queue: halting vehicles per incoming lane per second; "
        "wait: halting veh-s per vehicle entered |",
        "| teleports | disabled |",
        "| training seeds | the paper trains once; we train each pattern once per seed, report the spread |",
        "",
    ]
    return "\n".join(lines)


def q_network(dqn: dict) -> str:
    """The Q-network of a preset in words, e.g.
    ``MLP: observation (...) -> 64 -> 64 -> 8 phases, ReLU, linear head``."""
    layers = " -> ".join(str(h) for h in dqn["hidden"])
    head = "dueling head (V + A - mean A)" if dqn.get("dueling") else "linear head"
    return f"MLP: observation (12 queues in the paper's state) -> {layers} -> 8 phases, ReLU, {head}"


def _cell(c: dict, many: bool) -> str:
    if many:
        return (
            f"{c['avg_queue']:.2f} [{c['avg_queue_best']:.2f}, {c['avg_queue_worst']:.2f}] / "
            f"{c['avg_wait']:.2f} [{c['avg_wait_best']:.2f}, {c['avg_wait_worst']:.2f}]"
        )
    return (
        f"{c['avg_queue']:.2f} (±{c['avg_queue_ci95']:.2f}) / {c['avg_wait']:.2f} (±{c['avg_wait_ci95']:.2f})"
    )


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
    except (ValueError, FileNotFoundError, ExecutorError) as err:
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
    raise SystemExit(main())
