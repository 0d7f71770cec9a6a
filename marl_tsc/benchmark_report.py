"""The benchmark's ``report.md``: per scenario a table with paired comparisons against
max-pressure and against the best baseline, gridlocks and deadlock rings, RESCO's published
numbers where it has them, and the training curves."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from marl_tsc.evaluation import Evaluation
from marl_tsc.metrics import GRIDLOCK_QUEUE
from marl_tsc.pipeline import Study
from marl_tsc.plots import learning_curves
from marl_tsc.presets import Preset
from marl_tsc.protocols import LEARNER, REFERENCE, RESCO_PUBLISHED, map_timing
from marl_tsc.stats import paired
from marl_tsc.tables import markdown_table, mean_ci


def _fmt(value: Any, digits: int = 1) -> str:
    return (
        "-"
        if value in ("", None) or (isinstance(value, float) and math.isnan(value))
        else f"{value:.{digits}f}"
    )


def wall_line(study: Study) -> str:
    """The wall times of the call that wrote the report, and what it found already done (a
    resumed benchmark reuses finished models and evaluation runs: its times are the call's own).
    The baselines' tuning runs in the trainings' pool, so the two share one time."""
    models = list(study.trained.values())
    reused = sum(m.trained_now == 0 for m in models)
    episodes = sum(len(e.rows) for e in study.evaluations)
    ran = sum(e.ran for e in study.evaluations)
    wall = study.wall_s
    first = (
        f"training and the baselines' tuning (one pool) {wall['training_and_tuning']:.0f} s"
        if "training_and_tuning" in wall
        else f"training {wall['training']:.0f} s"
    )
    line = f"Wall time of this call: {first}, evaluation {wall['evaluation']:.0f} s."
    if reused or ran < episodes:
        line += (
            f" It found {reused} of {len(models)} models trained and {episodes - ran} of {episodes} "
            "evaluation runs done before it (resumed), so these times are not those of a whole run."
        )
    return line


def report(
    study: Study,
    names: dict[str, str],
    rows: list[dict],
    preset: Preset,
    out: Path,
    protocol: str = "resco",
    tuning_runs: int = 0,
) -> str:
    """The benchmark's Markdown report (module docstring); writes the training curves.
    ``tuning_runs``: validation runs per baseline configuration (0: baselines untuned)."""
    lines = _preamble(study, preset, protocol, tuning_runs)
    lines[1:1] = ["", *answer(study, names, rows)]
    for evaluation, (net, name) in zip(study.evaluations, names.items(), strict=True):
        scenario_rows = [r for r in rows if r["scenario"] == name]
        baselines = [r for r in scenario_rows if r["training_seed"] == ""]
        best = min(baselines, key=lambda r: r["delay_eval"])["controller"]
        vs_best = {p["controller"]: p for p in paired(evaluation.rows, ["delay"], best)}
        timing = map_timing(protocol, name, (preset.env.get("delta", 10), preset.env.get("yellow", 3)))
        lines += [
            "",
            f"## {name}",
            "",
            f"`{net}`: {timing['delta']}-s decision steps with a {timing['yellow']}-s yellow inside",
            "",
            _scenario_table(evaluation, scenario_rows, best, vs_best),
        ]
        lines += _learner_lines(scenario_rows, best, vs_best)
        lines += _ring_lines(scenario_rows)
        lines += _published_lines(name, evaluation)
        logs = [study.trained[f"{name}/{LEARNER}_s{s}"].log for s in _seeds(rows, name)]
        if logs:
            figure = learning_curves({LEARNER: logs}, ["delay", "avg_queue"], out / name / "training.png")
            lines += ["", f"![{name} training]({figure.relative_to(out)})"]
    return "\n".join(lines) + "\n"


def answer(study: Study, names: dict[str, str], rows: list[dict]) -> list[str]:
    """The report's opening: per scenario, does the learner beat every tuned baseline, by how
    much, with paired 95% CIs (delay, s/veh), one row per training seed."""
    table = []
    for evaluation, name in zip(study.evaluations, names.values(), strict=True):
        scenario_rows = [r for r in rows if r["scenario"] == name]
        baselines = [r for r in scenario_rows if r["training_seed"] == ""]
        learned = [r for r in scenario_rows if r["training_seed"] != ""]
        if not baselines or not learned:
            continue
        best = min(baselines, key=lambda r: r["delay_eval"])
        vs_best = {p["controller"]: p for p in paired(evaluation.rows, ["delay"], best["controller"])}
        for row in learned:
            diff = vs_best[f"{LEARNER}_s{row['training_seed']}"]
            verdict = "yes" if diff["ci95_high"] < 0 else "no" if diff["ci95_low"] > 0 else "tie"
            table.append(
                [
                    name,
                    str(row["training_seed"]),
                    _ci(row["delay_eval"], row["delay_eval_ci95_low"], row["delay_eval_ci95_high"]),
                    f"{best['controller']} "
                    + _ci(best["delay_eval"], best["delay_eval_ci95_low"], best["delay_eval_ci95_high"]),
                    mean_ci(_as_summary(diff), 1),
                    f"{100 * -diff['mean_diff'] / best['delay_eval']:+.1f}%",
                    verdict,
                ]
            )
    if not table:
        return []
    header = ["scenario", "seed", "learner", "best tuned baseline", "paired difference", "gain", "beats it?"]
    wins = sum(r[-1] == "yes" for r in table)
    return [
        "## The answer",
        "",
        f"Does the learned controller beat the best tuned baseline? On {wins} of {len(table)} trainings "
        "its delay (s/veh, mean [95% CI] over the evaluation runs) is lower with a paired 95% CI "
        "that excludes 0 (`yes`); `no`: significantly higher; `tie`: the CI spans 0. Gain: the "
        "paired difference in percent of the baseline's delay.",
        "",
        markdown_table(header, table),
    ]


def _ci(mean: float, low: float, high: float) -> str:
    return mean_ci({"mean": mean, "ci95_low": low, "ci95_high": high}, 1)


def _preamble(study: Study, preset: Preset, protocol: str, tuning_runs: int) -> list[str]:
    """The report's title, what its columns mean, how the baselines were tuned, and its wall time."""
    tuning = (
        f"Baselines tuned on {tuning_runs} validation runs (seeds 200000+) per configuration of "
        f"`marl_tsc.tuning.CITY_GRIDS`, selected on mean {preset.validation_metric} (the learner's "
        "selection rule); each row shows the options selected."
        if tuning_runs
        else "Baselines with their default options (not tuned: `--no-tune`)."
    )
    extends = f" (extends {', '.join(f'`{b.stem}`' for b in preset.bases)})" if preset.bases else ""
    return [
        f"# Benchmark: protocol `{protocol}`, learner preset `{preset.name}`{extends}",
        "",
        "Delay: time loss + departure delay per scheduled vehicle (s/veh). `delay_eval`: mean over the "
        "evaluation runs [95% CI] (common random numbers; learner: the validation-selected model of each "
        "training seed); `best episode`: RESCO's way, the lowest delay of any training episode. "
        f"Paired: controller minus {REFERENCE} on the same seeds, mean [95% CI]. A run gridlocks "
        f"when its mean queue exceeds {GRIDLOCK_QUEUE:g} veh/lane; it deadlocks when vehicles stand in a "
        "ring, each waiting for the next (a deadlock only a teleport would break; `deadlocked` in "
        "marl_tsc.metrics).",
        "",
        tuning,
        "",
        wall_line(study),
    ]


def _scenario_table(evaluation: Evaluation, rows: list[dict], best: str, vs_best: dict[str, dict]) -> str:
    """One scenario's table: every controller's delay, its paired differences, gridlocks."""
    vs_reference = {p["controller"]: p for p in evaluation.paired if p["metric"] == "delay"}
    table = []
    for row in rows:
        learned = row["training_seed"] != ""
        label = row["controller"] + (
            f" (seed {row['training_seed']})"
            if learned
            else f" `{row['options']}`"
            if row["options"] not in ("", "{}")
            else ""
        )
        key = f"{LEARNER}_s{row['training_seed']}" if learned else row["controller"]
        delay = {"mean": row["delay_eval"], "ci95_low": row["delay_eval_ci95_low"]}
        delay["ci95_high"] = row["delay_eval_ci95_high"]
        table.append(
            [
                label,
                mean_ci(delay, 1),
                mean_ci(vs_reference.get(key) and _as_summary(vs_reference[key]), 1),
                mean_ci(_as_summary(vs_best[key]), 1) if learned else "-",
                _fmt(row["delay_best_episode"]),
                _fmt(row["waiting_time_eval"]),
                f"{row['gridlocked_runs']}/{row['runs']}",
                f"{row['deadlocked_runs']}/{row['runs']}",
            ]
        )
    header = [
        "controller",
        "delay_eval",
        f"paired vs {REFERENCE}",
        f"paired vs best baseline ({best})",
        "best episode",
        "waiting_time",
        "gridlock",
        "deadlock",
    ]
    return markdown_table(header, table)


def _learner_lines(rows: list[dict], best: str, vs_best: dict[str, dict]) -> list[str]:
    """The verdict: on how many training seeds the learner is below the best baseline."""
    learned = [r for r in rows if r["training_seed"] != ""]
    if not learned:
        return []
    below = [r for r in learned if vs_best[f"{LEARNER}_s{r['training_seed']}"]["ci95_high"] < 0]
    evals = [r["delay_eval"] for r in learned]
    bests = [r["delay_best_episode"] for r in learned]
    return [
        "",
        f"{LEARNER} below the best baseline ({best}, lowest delay_eval) with a paired 95% CI "
        f"that excludes 0 on {len(below)} of {len(learned)} training seeds.",
        "",
        f"{LEARNER} over {len(learned)} training seeds: "
        f"delay_eval mean {sum(evals) / len(evals):.1f}, "
        f"worst seed {max(evals):.1f}; best episode mean {sum(bests) / len(bests):.1f}, "
        f"worst seed {max(bests):.1f}.",
    ]


def _ring_lines(rows: list[dict]) -> list[str]:
    """Which controllers' runs held a deadlock ring, and whether ``release_rings`` broke them."""
    ringed = [r for r in rows if r["deadlocked_runs"]]
    if not ringed:
        return []
    counts = ", ".join(
        f"{r['controller']}{' seed ' + str(r['training_seed']) if r['training_seed'] != '' else ''} "
        f"{r['deadlocked_runs']}/{r['runs']}"
        for r in ringed
    )
    released = sum(int(r["released_runs"]) for r in ringed)
    return [
        "",
        f"Deadlock rings (metric `deadlocked`: vehicles each waiting for the next) in: {counts}. "
        + (
            f"Env option `release_rings` broke them (a vehicle of each ring moved on, "
            f"metric `released`; {released} runs), a departure from RESCO's protocol."
            if released
            else "With teleports off a ring stands to the end of its run, so the means above "
            "also say how many runs ringed; a comparison on this scenario needs runs enough "
            "to count them."
        ),
    ]


def _published_lines(name: str, evaluation: Evaluation) -> list[str]:
    """RESCO's published delays for this map, and the network programs' lowest run beside its FIXED."""
    published = RESCO_PUBLISHED.get(name)
    if not published:
        return []
    lines = [
        "",
        "RESCO's published delays (its repository, lowest training episode): "
        + ", ".join(f"{k} {v:.1f}" for k, v in published.items())
        + ".",
    ]
    programs = [float(r["delay"]) for r in evaluation.rows if r["controller"] == "fixed"]
    if programs and "FIXED" in published:
        lines += [
            "",
            f"Calibration: the network's own programs (`fixed`) at their lowest of "
            f"{len(programs)} evaluation runs here: {min(programs):.1f} s/veh (RESCO's way of "
            f"reporting), against RESCO's FIXED (its fixed-time baseline) "
            f"{published['FIXED']:.1f}; where both ran the network's programs, the difference "
            "is the simulator's (SUMO version, seeds, options).",
        ]
    return lines


def _as_summary(p: dict) -> dict:
    return {"mean": p["mean_diff"], "ci95_low": p["ci95_low"], "ci95_high": p["ci95_high"]}


def _seeds(rows: list[dict], name: str) -> list[int]:
    return [r["training_seed"] for r in rows if r["scenario"] == name and r["training_seed"] != ""]
