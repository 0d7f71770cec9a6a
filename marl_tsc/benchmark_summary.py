"""The benchmark's ``summary.csv``: one row per scenario and controller (and training seed,
for the learner); the columns are :data:`SUMMARY_COLUMNS` (the benchmark module's docstring
says what each holds)."""

from __future__ import annotations

import json
from collections.abc import Sequence

from marl_tsc.evaluation import Evaluation
from marl_tsc.learner import load_checkpoint, model_description
from marl_tsc.metrics import GRIDLOCK_QUEUE
from marl_tsc.pipeline import TrainedModel
from marl_tsc.protocols import LEARNER

SUMMARY_COLUMNS = (
    "scenario",
    "controller",
    "training_seed",
    "delay_best_episode",
    "delay_eval",
    "delay_eval_ci95_low",
    "delay_eval_ci95_high",
    "delay_eval_median",
    "waiting_time_eval",
    "avg_queue_eval",
    "throughput_eval",
    "gridlocked_runs",
    "deadlocked_runs",
    "released_runs",
    "runs",
    "options",
    "model",
)


def summary_rows(
    name: str,
    evaluation: Evaluation,
    trained: dict[str, TrainedModel],
    order: Sequence[str],
    options: dict[str, dict] | None = None,
) -> list[dict]:
    """``summary.csv``'s rows of one scenario (module docstring), controllers in ``order``;
    ``options``: the baselines' options (their defaults where absent)."""
    options = options or {}
    stats = {(s["controller"], s["metric"]): s for s in evaluation.summary}
    evaluated = {s["controller"] for s in evaluation.summary}
    rows = []
    for controller in (c for c in order if c in evaluated):
        runs = [r for r in evaluation.rows if r["controller"] == controller]
        model = trained.get(f"{name}/{controller}")
        delay = stats[(controller, "delay")]
        rows.append(
            {
                "scenario": name,
                "controller": LEARNER if model else controller,
                "training_seed": int(controller.rsplit("_s", 1)[1]) if model else "",
                "delay_best_episode": min(float(r["delay"]) for r in model.log) if model else "",
                "delay_eval": delay["mean"],
                "delay_eval_ci95_low": delay["ci95_low"],
                "delay_eval_ci95_high": delay["ci95_high"],
                "delay_eval_median": delay["median"],
                "waiting_time_eval": stats[(controller, "waiting_time")]["mean"],
                "avg_queue_eval": stats[(controller, "avg_queue")]["mean"],
                "throughput_eval": stats[(controller, "throughput")]["mean"],
                "gridlocked_runs": sum(float(r["avg_queue"]) > GRIDLOCK_QUEUE for r in runs),
                "deadlocked_runs": sum(float(r["deadlocked"]) > 0 for r in runs),
                "released_runs": sum(float(r.get("released") or 0) > 0 for r in runs),
                "runs": len(runs),
                "options": "" if model else json.dumps(options.get(controller, {}), sort_keys=True),
                "model": model_description(load_checkpoint(model.model)) if model else "",
            }
        )
    return rows
