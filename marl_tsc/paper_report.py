"""The replication report: Markdown built from a replication's results (:mod:`marl_tsc.paper`).

Every number in it is one the run measured; the paper's numbers stand beside them.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Callable, Sequence
from pathlib import Path

from generators.netconvert import sumo_version
from marl_tsc.files import read_csv
from marl_tsc.metrics import GRIDLOCK_QUEUE
from marl_tsc.paper import (
    BENCHMARKS,
    PAPER_IMPROVEMENT,
    PAPER_TABLE_IV,
    TEST_PATTERNS,
    TRAIN_PATTERNS,
    model_label,
    q_network,
    seed_label,
)
from marl_tsc.tables import markdown_table


def versions() -> dict[str, str]:
    import numpy
    import torch

    return {
        "python": platform.python_version(),
        "sumo": sumo_version(),
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}",
    }


def time_in_sumo(profile: dict[str, float]) -> str:
    """One sentence: the share of the episodes' time (summed over processes) spent inside
    SUMO's step, in training and in evaluation (:attr:`marl_tsc.pipeline.Study.profile`)."""
    parts = [
        f"{phase} {profile[f'{phase}_sumo_s'] / profile[f'{phase}_episode_s']:.0%}"
        for phase in ("training", "evaluation")
        if profile.get(f"{phase}_episode_s")
    ]
    return f"Time inside SUMO's step, share of the episodes' time: {', '.join(parts)}. " if parts else ""


def report(results: dict, logs: dict[str, list[dict]]) -> str:
    """The replication report, Markdown; every number is what this run measured. One section
    per artefact of the paper, then what the run shows and the choices the paper left open."""
    sections = (
        _header(results),
        _fig4(results, logs),
        _table4(results),
        _fig5(results),
        _against_every_benchmark(results),
        _generalisation(results),
        _what_this_run_shows(results),
        _choices(results),
    )
    return "\n".join(line for section in sections for line in section)


def _header(results: dict) -> list[str]:
    """Title, budget, seeds, env options, wall times and versions."""
    runs, episodes, seeds = results["runs"], results["episodes"], results["seeds"]
    lines = ["# Replication: Guo, Wang, Chan, Askary (ITSC 2019)", ""]
    if results["quick"]:
        lines += ["**Quick mode**: a smoke test with a tiny budget; the numbers below mean nothing.", ""]
    return [
        *lines,
        f"Preset `{results['preset']}`; {episodes} training episodes per pattern and training seed; "
        f"training seeds {seeds}; {runs} evaluation runs per model, benchmark and pattern (SUMO seeds "
        f"100000+, the same for every controller); env options `{results['env_options']}`.",
        "",
        f"Wall time: training {results['wall_s']['training']:.0f} s, "
        f"evaluation {results['wall_s']['evaluation']:.0f} s, "
        f"total {results['wall_s']['total']:.0f} s. {time_in_sumo(results.get('profile', {}))}"
        f"Versions: `{results['versions']}`.",
        "",
    ]


def _fig4(results: dict, logs: dict[str, list[dict]]) -> list[str]:
    """Fig. 4: the training curves, and each model's first and last episode."""
    seeds = results["seeds"]
    return [
        "## Fig. 4: training convergence",
        "",
        "![Fig. 4](fig4_training.png)",
        "",
        ("Mean over training seeds, shaded from the best to the worst seed." if len(seeds) > 1 else ""),
        "",
        markdown_table(
            [
                "trained on",
                "seed",
                "first episode queue / wait",
                "last episode queue / wait",
                "last episode final queue",
                "last episode phase counts",
            ],
            [_training_row(p, s, logs[model_label(p, s)]) for p in TRAIN_PATTERNS for s in seeds],
        ),
        "",
        "A policy that holds one phase shows as one dominant phase count and a large final queue.",
        "",
    ]


def _table4(results: dict) -> list[str]:
    """Table IV: every model on every pattern, ours beside the paper's, and gridlocked seeds."""
    runs, seeds = results["runs"], results["seeds"]
    many = len(seeds) > 1
    cells = {(r["train"], r["test"]): r for r in results["table4"]}
    spread = (
        f"mean over the {len(seeds)} training seeds of each model's mean over {runs} runs, best and "
        "worst seed in brackets"
        if many
        else f"mean over {runs} runs, 95% CI half-widths in brackets"
    )
    gridlocked = [
        f"{c['train']}->{c['test']}: {c['gridlocked_seeds']}"
        for c in results["table4"]
        if c["gridlocked_seeds"]
    ]
    return [
        "## Table IV: generalisation",
        "",
        f"Average queue length (vehicles per lane) / average wait time (s per vehicle). Ours: {spread}.",
        "",
        "**Ours**",
        "",
        _train_test_table(lambda t, d: _cell(cells[(t, d)], many)),
        "",
        "**Paper**",
        "",
        _train_test_table(
            lambda t, d: f"{cells[(t, d)]['paper_avg_queue']:.2f} / {cells[(t, d)]['paper_avg_wait']:.2f}"
        ),
        "",
        f"Gridlocked seeds (mean queue > {GRIDLOCK_QUEUE:g} veh/lane): {', '.join(gridlocked) or 'none'}.",
        "",
    ]


def _fig5(results: dict) -> list[str]:
    """Fig. 5: RL against the benchmarks per pattern, and the improvement over delay_based."""
    seeds = results["seeds"]
    many = len(seeds) > 1
    lines = [
        "## Fig. 5: RL against the benchmarks",
        "",
        "![Fig. 5 queue](fig5_avg_queue.png)",
        "",
        "![Fig. 5 wait](fig5_avg_wait.png)",
        "",
        "RL (`dqn`) on pattern Pk is the model trained on Pk (on P4: trained on P1)"
        + (", every training seed's runs in one box" if many else "")
        + ". Means per controller and pattern; dqn: "
        + ("mean over seeds [best, worst seed]" if many else "[95% CI]")
        + ", benchmarks: [95% CI over runs]:",
        "",
    ]
    means = {(m["controller"], m["demand"], m["metric"]): m for m in results["fig5_means"]}
    for metric in ("avg_queue", "avg_wait", "time_loss"):
        table = [
            [c, *(_low_high(means[(c, d, metric)]) for d in TEST_PATTERNS)] for c in ["dqn", *BENCHMARKS]
        ]
        lines += [f"**{metric}**", "", markdown_table(["controller", *TEST_PATTERNS], table), ""]
    lines += [
        "Improvement of RL over the time-loss-based benchmark (delay_based), paired on seeds, "
        "100 x (delay_based - RL) / delay_based, per training seed:",
        "",
    ]
    by = {(p["controller"], p["demand"], p["metric"]): p for p in results["improvement_vs_delay_based"]}
    lines.append(
        markdown_table(
            ["pattern", "seed", "queue: ours [95% CI of the difference, veh]", "wait: ours [95% CI, s]"],
            [
                [p, s, *(_improvement(by[(seed_label(s), p, m)]) for m in ("avg_queue", "avg_wait"))]
                for p in TEST_PATTERNS
                for s in seeds
            ],
        )
    )
    lo_q, hi_q = PAPER_IMPROVEMENT["avg_queue"]
    lo_w, hi_w = PAPER_IMPROVEMENT["avg_wait"]
    return [
        *lines,
        "",
        f"The paper states {lo_q:.0f}-{hi_q:.0f}% (queue) and {lo_w:.0f}-{hi_w:.0f}% (wait).",
        "",
    ]


def _against_every_benchmark(results: dict) -> list[str]:
    """Per benchmark and pattern, the training seeds whose model is significantly better."""
    return [
        "## RL against every benchmark, over training seeds",
        "",
        f"Per pattern, the training seeds (of {len(results['seeds'])}) whose matched model is "
        "significantly lower than the benchmark on both queue and wait (paired 95% CI of the "
        "difference below 0), and those significantly higher on either; improvement in percent of "
        "the benchmark's mean, mean over seeds [lowest, highest].",
        "",
        markdown_table(
            [
                "benchmark",
                "pattern",
                "better on both",
                "worse on either",
                "queue improvement",
                "wait improvement",
            ],
            [
                [
                    r["benchmark"],
                    r["demand"],
                    r["better"],
                    r["worse"],
                    _pct(r, "avg_queue"),
                    _pct(r, "avg_wait"),
                ]
                for r in results["rl_vs_benchmarks"]
            ],
        ),
    ]


def _generalisation(results: dict) -> list[str]:
    """Each model paired with max-pressure on every pattern."""
    gen = {(r["train"], r["test"]): r for r in results["generalisation"]}

    def verdict(g: dict) -> str:
        return f"{g['better']}/{g['seeds']} ({g['worse']} worse), {_pct(g, 'avg_queue')}"

    return [
        "",
        "## Generalisation against max-pressure, over training seeds",
        "",
        "Each model trained on the row's pattern, paired with max-pressure on the column's pattern: "
        "seeds significantly better on both queue and wait / seeds (significantly worse on either), "
        "queue improvement mean over seeds [lowest, highest].",
        "",
        _train_test_table(lambda t, d: verdict(gen[(t, d)])),
    ]


def _what_this_run_shows(results: dict) -> list[str]:
    """The run's verdicts in two lines."""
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
    return [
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


def _choices(results: dict) -> list[str]:
    """The choices the paper left open, as this run made them."""
    return [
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


def _train_test_table(cell: Callable[[str, str], str]) -> str:
    """Markdown table: a row per training pattern, a column per test pattern, ``cell(train, test)``."""
    return markdown_table(
        ["train \\ test", *TEST_PATTERNS], [[t, *(cell(t, d) for d in TEST_PATTERNS)] for t in TRAIN_PATTERNS]
    )


def _training_row(pattern: str, seed: int, log: list[dict]) -> list:
    first, last = log[0], log[-1]
    counts = [last[f"action_{k}"] for k in range(8)]
    return [
        pattern,
        seed,
        f"{first['avg_queue']:.2f} / {first['avg_wait']:.1f}",
        f"{last['avg_queue']:.2f} / {last['avg_wait']:.1f}",
        f"{last['final_queue']:.0f}",
        counts,
    ]


def _low_high(v: dict) -> str:
    return f"{v['mean']:.2f} [{v['low']:.2f}, {v['high']:.2f}]"


def _improvement(p: dict) -> str:
    return f"{p['improvement_pct']:.1f}% [{p['ci95_low']:.2f}, {p['ci95_high']:.2f}]"


def _pct(r: dict, metric: str) -> str:
    """Mean improvement over seeds [lowest, highest], percent."""
    return f"{r[f'{metric}_pct']:.1f}% [{r[f'{metric}_pct_min']:.1f}, {r[f'{metric}_pct_max']:.1f}]"


def _cell(c: dict, many: bool) -> str:
    if many:
        return (
            f"{c['avg_queue']:.2f} [{c['avg_queue_best']:.2f}, {c['avg_queue_worst']:.2f}] / "
            f"{c['avg_wait']:.2f} [{c['avg_wait_best']:.2f}, {c['avg_wait_worst']:.2f}]"
        )
    return (
        f"{c['avg_queue']:.2f} (±{c['avg_queue_ci95']:.2f}) / {c['avg_wait']:.2f} (±{c['avg_wait_ci95']:.2f})"
    )


def compare_sweeps(sweeps: Sequence[Path]) -> str:
    """Markdown: the trained models of sweeps over training seeds (e.g. one per preset) side by
    side, with each sweep's baselines and the paper's own Table IV cell (trained and tested on
    the same pattern)."""
    lines = [
        "| scenario | controller | seeds | avg queue: mean over seeds [best, worst] | avg wait (s) | "
        "delay (s) | gridlocked seeds |",
        "|---|---|---|---|---|---|---|",
    ]
    baselines: dict[tuple[str, str], dict[str, float]] = {}
    for sweep in sweeps:
        name = "preset " + json.loads((sweep / "sweep.json").read_text())["preset"]
        seeds = {(r["scenario"], r["metric"]): r for r in read_csv(sweep / "over_seeds.csv")}
        for r in read_csv(sweep / "summary.csv"):  # baselines run at each sweep's own delta
            if not r["controller"].startswith("dqn_s"):
                key = (r["scenario"], f"{r['controller']} ({name})")
                baselines.setdefault(key, {})[r["metric"]] = float(r["mean"])
        for scenario in dict.fromkeys(s for s, _ in seeds):
            q, w, d = (seeds.get((scenario, m)) for m in ("avg_queue", "avg_wait", "delay"))
            lines.append(
                f"| {scenario} | DQN, {name} | {q['seeds']} | {float(q['mean']):.2f} "
                f"[{float(q['best']):.2f}, {float(q['worst']):.2f}] | {float(w['mean']):.2f} "
                f"[{float(w['best']):.2f}, {float(w['worst']):.2f}] | {float(d['mean']):.1f} | "
                f"{q['gridlocked']} |"
            )
    for (scenario, controller), metrics in sorted(baselines.items()):
        lines.append(
            f"| {scenario} | {controller} | - | {metrics['avg_queue']:.2f} | {metrics['avg_wait']:.2f} | "
            f"{metrics['delay']:.1f} | - |"
        )
    for scenario in dict.fromkeys(scenario for scenario, _ in baselines):
        pattern = scenario.rsplit("__", 1)[-1]
        if (pattern, pattern) in PAPER_TABLE_IV:
            queue, wait = PAPER_TABLE_IV[(pattern, pattern)]
            lines.append(f"| {scenario} | paper's DQN (Table IV) | - | {queue:.2f} | {wait:.2f} | - | - |")
    return "\n".join(lines) + "\n"
