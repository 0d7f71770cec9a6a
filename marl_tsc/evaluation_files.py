"""What an evaluation writes and reads back: the columns of ``episodes.csv``, its finished rows
read again on a resume, and the Markdown report (:mod:`marl_tsc.evaluation` runs the episodes).

Units of the metrics: ``avg_queue`` veh/lane, ``avg_wait``, ``time_loss``, ``delay``,
``travel_time`` and ``waiting_time`` s (per vehicle), ``throughput``, ``final_queue``,
``teleports``, ``collisions`` vehicles, ``deadlocked`` and ``released`` counts per episode
(:mod:`marl_tsc.metrics`); ``wall_s`` and ``sumo_s`` wall seconds of the episode and of SUMO's
step inside it.
"""

from __future__ import annotations

import csv
import io
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from marl_tsc.executor import Outcome
from marl_tsc.files import write_csv
from marl_tsc.tables import markdown_table, summary_table

METRICS = (
    "avg_queue",
    "avg_wait",
    "time_loss",
    "delay",
    "travel_time",
    "waiting_time",
    "throughput",
    "final_queue",
    "teleports",
    "collisions",
    "deadlocked",
    "released",
)
PLOT_METRICS = ("avg_queue", "avg_wait", "time_loss", "delay")
KEY = ("controller", "demand", "run", "seed", "model")
COLUMNS = (*KEY, *METRICS, "wall_s", "sumo_s")  # sumo_s: wall seconds inside SUMO's step (profile)


def read_rows(path: Path) -> list[dict]:
    """Finished rows of an earlier run. A last line without its newline was cut mid-write (a
    cut number may still parse): it is dropped, said on stderr, and the file rewritten, so the
    next row starts on a line of its own."""
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    cut = 0
    if text and not text.endswith("\n"):
        text, cut = text[: text.rfind("\n") + 1], 1
        print(f"{path}: dropped 1 partly written row (an interrupted write); it runs again", file=sys.stderr)
    rows = list(csv.DictReader(io.StringIO(text, newline="")))
    columns = list(COLUMNS)
    good = []
    for row in rows:
        try:
            good.append(
                {
                    **{k: row[k] for k in ("controller", "demand", "model")},
                    **{k: int(row[k]) for k in ("run", "seed")},
                    **{k: float(row[k]) for k in (*METRICS, "wall_s")},
                    "sumo_s": float(row.get("sumo_s") or "nan"),  # rows written before it was kept
                }
            )
        except (KeyError, TypeError, ValueError):
            continue
    if len(good) != len(rows):
        missing = sorted(set(columns) - set(rows[0]) - {"sumo_s"})  # an older version's file
        why = f"without the column(s) {missing} (an older version)" if missing else "unreadable"
        print(f"{path}: {len(rows) - len(good)} row(s) {why}; they run again", file=sys.stderr)
    if cut or len(good) != len(rows) or (rows and list(rows[0]) != columns):
        write_csv(path, good, columns)
    return good


def merged_config(path: Path, config: dict, controllers: Sequence[str], evaluated: set[str]) -> dict:
    """The ``config.json`` to write for an evaluation of ``config`` into the folder of ``path``,
    which may hold an earlier one; ``controllers``: those evaluated now; ``evaluated``: those
    with rows in its ``episodes.csv``. An evaluation that adds controllers (one more training
    seed of a benchmark, one more baseline) goes on in the same folder: the earlier rows stay
    and only the new controllers run. Refused (``ValueError`` naming the folder and what
    differs) where a row already written would mean something else now: another network,
    evaluation seed or env options, or other options of a controller that has rows."""
    config = json.loads(json.dumps(config))  # tuples as lists, as the file holds them
    previous = json.loads(path.read_text(encoding="utf-8")) if path.exists() else config
    old_options = previous.get("controller_options", {})
    new_options = config["controller_options"]
    differ = [k for k in ("net", "seed", "env_options") if previous.get(k) != config[k]]
    differ += [
        f"options of {name}"
        for name in sorted(evaluated & set(controllers))
        if old_options.get(name, {}) != new_options.get(name, {})
    ]
    if differ:
        raise ValueError(
            f"{path.parent} holds an evaluation with another configuration ({', '.join(differ)} "
            f"differ; it holds {previous}); use a new --out or delete the folder"
        )
    # the controllers run now are recorded with the options they run with (none: no entry);
    # the others keep the entry that their rows were written under
    kept = {name: options for name, options in old_options.items() if name not in controllers}
    now = {name: options for name, options in new_options.items() if name in controllers}
    return {**config, "controller_options": {**kept, **now}}


def drop_other_models(path: Path, rows: list[dict], models: dict[str, str]) -> list[dict]:
    """Rows of ``path`` without those of a controller evaluated now with another model (a
    retrained checkpoint): they are removed from the file too, never scored."""
    kept = [r for r in rows if r["controller"] not in models or r["model"] == models[r["controller"]]]
    if len(kept) != len(rows):
        write_csv(path, kept, COLUMNS)
    return kept


def report(
    summary: list[dict],
    comparison: list[dict],
    controllers: Sequence[str],
    demands: Sequence[str],
    ran: int,
    wall_s: float,
    episode_s: float,
    failures: list[Outcome],
    forced: Sequence[str] = (),
) -> str:
    """The Markdown report of an evaluation; ``forced``: trained models run on a network other
    than their own (``--force``), said at the top. ``wall_s`` runs from opening the evaluation to
    finishing it, so where its episodes shared a pool with other work (the benchmark's tuning
    beside the trainings) it includes that work's time; ``episode_s``, the episodes' own wall
    seconds summed over workers, does not."""
    timing = (
        f"Episodes run now: {ran} ({episode_s:.1f} s in its episodes, summed over workers); "
        f"wall time from opening to finishing {wall_s:.1f} s."
    )
    parts = ["# Evaluation", "", timing, ""]
    if forced:
        parts += [
            f"Generalisation: {', '.join(forced)} may run on a network they were not trained on (--force).",
            "",
        ]
    for metric in PLOT_METRICS:
        parts += [f"## {metric}: mean [95% CI]", "", summary_table(summary, controllers, demands, metric), ""]
        parts += [f"![{metric}](box_{metric}.png)", ""]
    if comparison:
        parts += [
            f"## Paired against {comparison[0]['reference']} (same seeds)",
            "",
            "Improvement = 100 x (reference - controller) / reference; positive is better.",
            "",
            markdown_table(
                ["controller", "demand", "metric", "mean diff [95% CI]", "improvement %"],
                [
                    [
                        p["controller"],
                        p["demand"],
                        p["metric"],
                        f"{p['mean_diff']:.2f} [{p['ci95_low']:.2f}, {p['ci95_high']:.2f}]",
                        f"{p['improvement_pct']:.1f}",
                    ]
                    for p in comparison
                    if p["metric"] in PLOT_METRICS
                ],
            ),
            "",
        ]
    if failures:
        parts += ["## Failed episodes", ""] + [f"- {asdict(f.task)}: {f.error}" for f in failures] + [""]
    return "\n".join(parts)
