"""The paper in one place: Guo, Wang, Chan, Askary (ITSC 2019), its tables and the analysis of a
replication against them.

Its study: the Q-network is trained on patterns P1, P2, P3 and tested on P1-P4 (Table IV), and
RL is compared with three benchmarks (fixed-time, gap-based actuated, time-loss-based) on each
pattern (Fig. 5), RL on Pk being the model trained on Pk (on the test-only P4: trained on P1).
Here every model is trained once per training seed and every table reports the spread.

Model labels: the model trained on pattern ``P`` with training seed ``s`` is ``dqn_P_s{s}``
(its checkpoint ``models/P_s{s}.pt``); Fig. 5's matched model of seed ``s`` is ``dqn_s{s}``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from marl_tsc.metrics import gridlocked
from marl_tsc.stats import describe, paired

TRAIN_PATTERNS = ("P1", "P2", "P3")
TEST_PATTERNS = ("P1", "P2", "P3", "P4")
BENCHMARKS = ("fixed", "actuated", "delay_based", "max_pressure", "lqf")
"""the paper's three benchmarks (IV-D), then max-pressure and longest-queue-first"""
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


def model_name(pattern: str, seed: int) -> str:
    """File stem of the model trained on ``pattern`` with training seed ``seed``: ``P1_s0``."""
    return f"{pattern}_s{seed}"


def model_label(pattern: str, seed: int) -> str:
    """Controller label of that model in result tables: ``dqn_P1_s0``."""
    return f"dqn_{model_name(pattern, seed)}"


def seed_label(seed: int) -> str:
    """Controller label of Fig. 5's matched model of training seed ``seed``: ``dqn_s0``."""
    return f"dqn_s{seed}"


def models(seeds: Sequence[int]) -> dict[str, tuple[str, int]]:
    """Every model of a replication: label -> (training pattern, training seed)."""
    return {model_label(p, s): (p, s) for s in seeds for p in TRAIN_PATTERNS}


def table_iv_by_seed(summary: list[dict], seeds: Sequence[int]) -> list[dict]:
    """Rows (train, test, seed): that model's mean queue / wait over the evaluation runs."""
    mean = {(s["controller"], s["demand"], s["metric"]): s["mean"] for s in summary}
    return [
        {
            "train": train_p,
            "test": test_p,
            "seed": seed,
            "avg_queue": mean[(model_label(train_p, seed), test_p, "avg_queue")],
            "avg_wait": mean[(model_label(train_p, seed), test_p, "avg_wait")],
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
            row["gridlocked_seeds"] = sum(gridlocked(r["avg_queue"]) for r in cell)
            row["paper_avg_queue"], row["paper_avg_wait"] = PAPER_TABLE_IV[(train_p, test_p)]
            rows.append(row)
    return rows


def fig5(rows: list[dict], trained: dict[str, tuple[str, int]]) -> list[dict]:
    """Benchmarks' rows plus, per training seed, the matched model's rows as ``dqn_s{seed}``;
    ``trained``: label -> (pattern, seed) of the models (:func:`models`)."""
    selected = []
    for row in rows:
        if row["controller"] in BENCHMARKS:
            selected.append(row)
        elif row["controller"] in trained:
            pattern, seed = trained[row["controller"]]
            if pattern == FIG5_MODEL[row["demand"]]:
                selected.append({**row, "controller": seed_label(seed)})
    return selected


def fig5_means(summary: list[dict], seeds: Sequence[int]) -> list[dict]:
    """Per pattern and metric: RL (matched model) mean over seeds [best, worst seed] and each
    benchmark's mean with its 95% CI over the evaluation runs."""
    cell = {(s["controller"], s["demand"], s["metric"]): s for s in summary}
    out = []
    for metric in ("avg_queue", "avg_wait", "time_loss"):
        for demand in TEST_PATTERNS:
            per_seed = [cell[(model_label(FIG5_MODEL[demand], s), demand, metric)]["mean"] for s in seeds]
            out.append(
                {
                    "metric": metric,
                    "demand": demand,
                    "controller": "dqn",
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
        pct = [cell[(m, metric)]["improvement_pct"] for m in models] or [math.nan]  # nan: no model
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


def generalisation(
    rows: list[dict], trained: dict[str, tuple[str, int]], reference: str = "max_pressure"
) -> list[dict]:
    """Per (train, test) pattern, :func:`seeds_verdict` of the models trained on ``train``
    (one per seed) against ``reference`` on ``test``: the paper's Table IV question, paired."""
    pairs = [p for p in paired(rows, ["avg_queue", "avg_wait"], reference) if p["controller"] in trained]
    return [
        {"train": t, "test": d, "reference": reference}
        | seeds_verdict([p for p in pairs if p["demand"] == d and trained[p["controller"]][0] == t])
        for t in TRAIN_PATTERNS
        for d in TEST_PATTERNS
    ]


def q_network(dqn: dict) -> str:
    """The Q-network of a preset in words, e.g.
    ``MLP: observation (...) -> 64 -> 64 -> 8 phases, ReLU, linear head``."""
    layers = " -> ".join(str(h) for h in dqn["hidden"])
    head = "dueling head (V + A - mean A)" if dqn.get("dueling") else "linear head"
    return f"MLP: observation (12 queues in the paper's state) -> {layers} -> 8 phases, ReLU, {head}"
