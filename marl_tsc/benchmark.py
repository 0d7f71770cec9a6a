"""Benchmark protocols on SUMO scenarios: train the learner, run every baseline, one table.

    python -m marl_tsc.benchmark --protocol resco --net A.sumocfg [B.sumocfg ...] --seeds 0 1 2 --out DIR

Protocol ``resco`` is RESCO's (Ault & Sharon, NeurIPS 2021; preset ``resco``): decisions every
10 s with the 3-s yellow inside the step (env timing ``fixed_step``), each scenario's own hour,
teleports off, a new SUMO seed every training episode, 100 training episodes, and the delay
metric (time loss + departure delay of every scheduled vehicle, s/veh). For every scenario the
learner trains once per training seed; the baselines (max-pressure, the network's own programs
``fixed``, ``actuated``, longest-queue-first ``lqf``, ``delay_based``) and the trained models
(validation-selected on the preset's validation seeds) run on the same evaluation seeds (common
random numbers). Before that, every baseline is tuned (:mod:`marl_tsc.tuning`, grid
:data:`marl_tsc.tuning.CITY_GRIDS`) on the validation seeds the learner's models are selected on
(200000+), by the same metric, and runs with the options it selected (``--no-tune``: defaults);
the tuning's runs share one pool with the trainings (below).
Written under ``--out``:

- ``summary.csv``: one row per scenario and controller (and training seed, for the learner):
  ``delay_best_episode`` (RESCO's number: the lowest delay of any training episode; learner
  rows only), ``delay_eval`` (ours: mean over the evaluation runs) with its 95% CI and median,
  and the stopped-time family beside it (``waiting_time_eval``, ``avg_queue_eval``), and the
  runs that gridlocked, that held a deadlock ring (``deadlocked_runs``) and in which env option
  ``release_rings`` broke one (``released_runs``), the baselines' ``options`` and the learner's
  ``model`` (which checkpoint ran: ``episode 80``, or ``ensemble of episodes 60 70 80 90``);
- ``report.md``: per scenario the table with RESCO's published numbers beside ours, paired
  differences against max-pressure and against the best baseline with 95% CIs, gridlocked
  and deadlocked runs, the network programs' lowest run beside RESCO's FIXED (a calibration of the simulator),
  and the training curves;
- per scenario ``{name}/models/s{seed}/`` (checkpoints, training logs), ``{name}/eval/``
  (the evaluation files of :mod:`marl_tsc.evaluate`) and ``{name}/tuning/`` (the validation
  runs of every baseline configuration, ``search.csv`` with their means, ``tuned.json`` with
  the options selected).

Everything resumes: a finished model trains no further, evaluated runs are not rerun.

Scheduling: the trainings and the tuning's validation runs, which do not depend on each other,
run in one pool (:func:`marl_tsc.pipeline.train_models`, ``alongside``), the trainings handed
out first, longest first (the scenarios with the most signalised junctions start first), the
short tuning runs last, so they fill the cores that the last trainings leave idle (3 trainings
on 2 cores: the third trains beside the tuning, not alone). The evaluations follow, once every
model and every baseline's options are known. No number depends on the order: every training
and every run is seeded by what it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_tsc.env import TrafficSignalEnv
from marl_tsc.evaluation import Evaluation
from marl_tsc.executor import ExecutorError, add_arguments, check_count
from marl_tsc.files import output_folder, write_csv, write_json, write_text
from marl_tsc.learner import load_checkpoint, model_description
from marl_tsc.metrics import GRIDLOCK_QUEUE
from marl_tsc.pipeline import (
    EvaluationPlan,
    ModelJob,
    Study,
    TrainedModel,
    evaluate_plans,
    train_models,
    training_config,
)
from marl_tsc.plots import learning_curves
from marl_tsc.presets import Preset, load_preset
from marl_tsc.stats import paired
from marl_tsc.tables import markdown_table, mean_ci
from marl_tsc.tuning import CITY_GRIDS, TuningRun, without_upstream

PROTOCOLS = {"resco": "resco"}
"""Protocol name -> the preset that fixes its env, learner and training budget."""

BASELINES = ("max_pressure", "fixed", "actuated", "lqf", "delay_based")
PROTOCOL_OPTIONS = ("delta", "yellow", "timing", "time_to_teleport", "horizon", "phases")
"""Env options a protocol fixes: a learner's preset may change anything else."""
REFERENCE = "max_pressure"
LEARNER = "dqn"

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

RESCO_PUBLISHED: dict[str, dict[str, float]] = {
    "cologne1": {
        "IDQN": 26.1,
        "IPPO": 43.2,
        "MPLight": 28.7,
        "FMA2C": 30.8,
        "MAXPRESSURE": 27.6,
        "MAXWAVE": 25.8,
        "FIXED": 54.6,
    },
    "cologne3": {
        "IDQN": 24.0,
        "IPPO": 24.0,
        "MPLight": 83.6,
        "FMA2C": 26.9,
        "MAXPRESSURE": 23.5,
        "MAXWAVE": 19.4,
        "FIXED": 37.6,
    },
    "cologne8": {
        "IDQN": 22.1,
        "IPPO": 21.6,
        "MPLight": 60.4,
        "FMA2C": 33.9,
        "MAXPRESSURE": 28.1,
        "MAXWAVE": 20.9,
        "FIXED": 58.0,
    },
    "ingolstadt1": {
        "IDQN": 21.5,
        "IPPO": 20.9,
        "MPLightFULL": 28.3,
        "FMA2C": 27.0,
        "MAXPRESSURE": 22.6,
        "MAXWAVE": 25.6,
        "FIXED": 38.1,
    },
    "ingolstadt7": {
        "IDQN": 31.2,
        "IPPO": 31.7,
        "MPLight": 48.2,
        "FMA2C": 51.4,
        "MAXPRESSURE": 39.3,
        "MAXWAVE": 65.6,
        "FIXED": 87.0,
    },
    "ingolstadt21": {
        "IDQN": 59.6,
        "IPPO": 93.1,
        "MPLight": 78.2,
        "FMA2C": 90.3,
        "MAXPRESSURE": 97.9,
        "MAXWAVE": 65.4,
        "FIXED": 118.4,
    },
}
"""RESCO's delays (s/veh), from its repository (Pi-Star-Lab/RESCO at fc65e91,
``resco_benchmark/utils/avg_timeLoss.py``): for each algorithm the lowest over training
episodes of the per-episode delay averaged over trials, RESCO's way of reporting; for FIXED and
MAXPRESSURE (no training) the lowest of their episodes. MAXWAVE is a baseline of RESCO's that
marl_tsc does not run; ingolstadt1 has MPLightFULL only. cologne8, ingolstadt1 and ingolstadt21
are read from the same repository's ``resco_benchmark/environments/`` (sumo-rl's copies differ:
two ingolstadt21 phases commented out, vehicle colours)."""


def _scenario_name(env: TrafficSignalEnv) -> str:
    return env.scenario.name.replace("/", "__")


def plan_benchmark(
    preset: Preset,
    nets: Sequence[str],
    seeds: Sequence[int],
    out: Path,
    runs: int,
    episodes: int | None,
    progress: bool = False,
    baselines: tuple[str, ...] = BASELINES,
) -> tuple[list[ModelJob], list[EvaluationPlan], dict[str, str]]:
    """The models to train and the evaluations to run; every scenario is read (and refused with
    its reason) before anything is simulated. Returns jobs, plans and net -> scenario name.

    Plans keep the order of ``nets``. Jobs are ordered longest first: the scenarios with the
    most agents (signalised junctions: a proxy for an episode's cost that needs no
    simulation) train first, ties in the order of ``nets``, each scenario's seeds in the order
    of ``seeds``. So with fewer workers than jobs the trainings that start last are the short
    ones, and fewer cores idle at the end while one long training finishes. Each training is
    deterministic given its job, so the order changes wall time only."""
    plans, names, agents, labels_of = [], {}, {}, {}
    for net in nets:
        env = TrafficSignalEnv(net=net, **preset.env)
        name = _scenario_name(env)
        if name in names.values():
            raise ValueError(f"--net names scenario {name!r} twice")
        names[net], agents[net] = name, len(env.possible_agents)
        labels = {f"{LEARNER}_s{seed}": f"{name}/{LEARNER}_s{seed}" for seed in seeds}
        labels_of[net] = labels
        plans.append(
            EvaluationPlan(
                net, None, (*labels, *baselines), runs, out / name / "eval", REFERENCE, models=labels
            )
        )
    jobs = []
    for net in sorted(nets, key=lambda n: -agents[n]):
        name, labels = names[net], labels_of[net]
        for seed in seeds:
            folder = out / name / "models" / f"s{seed}"
            config = training_config(
                preset,
                net,
                None,
                seed,
                folder / "model.pt",
                episodes=episodes,
                progress=progress,
                progress_position=len(jobs),
            )
            jobs.append(ModelJob(labels[f"{LEARNER}_s{seed}"], config, folder / "training.csv"))
    return jobs, plans, names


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
    tuning = (
        f"Baselines tuned on {tuning_runs} validation runs (seeds 200000+) per configuration of "
        f"`marl_tsc.tuning.CITY_GRIDS`, selected on mean {preset.validation_metric} (the learner's "
        "selection rule); each row shows the options selected."
        if tuning_runs
        else "Baselines with their default options (not tuned: `--no-tune`)."
    )
    extends = f" (extends {', '.join(f'`{b.stem}`' for b in preset.bases)})" if preset.bases else ""
    lines = [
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
    for evaluation, (net, name) in zip(study.evaluations, names.items(), strict=True):
        vs_reference = {p["controller"]: p for p in evaluation.paired if p["metric"] == "delay"}
        baselines = [r for r in rows if r["scenario"] == name and r["training_seed"] == ""]
        best = min(baselines, key=lambda r: r["delay_eval"])["controller"]
        vs_best = {p["controller"]: p for p in paired(evaluation.rows, ["delay"], best)}
        table = []
        for row in (r for r in rows if r["scenario"] == name):
            label = row["controller"] + (
                f" (seed {row['training_seed']})"
                if row["training_seed"] != ""
                else f" `{row['options']}`"
                if row["options"] not in ("", "{}")
                else ""
            )
            key = f"{LEARNER}_s{row['training_seed']}" if row["training_seed"] != "" else row["controller"]
            delay = {"mean": row["delay_eval"], "ci95_low": row["delay_eval_ci95_low"]}
            delay["ci95_high"] = row["delay_eval_ci95_high"]
            table.append(
                [
                    label,
                    mean_ci(delay, 1),
                    mean_ci(vs_reference.get(key) and _as_summary(vs_reference[key]), 1),
                    mean_ci(_as_summary(vs_best[key]), 1) if row["training_seed"] != "" else "-",
                    _fmt(row["delay_best_episode"]),
                    _fmt(row["waiting_time_eval"]),
                    f"{row['gridlocked_runs']}/{row['runs']}",
                    f"{row['deadlocked_runs']}/{row['runs']}",
                ]
            )
        lines += [
            "",
            f"## {name}",
            "",
            f"`{net}`",
            "",
            markdown_table(
                [
                    "controller",
                    "delay_eval",
                    f"paired vs {REFERENCE}",
                    f"paired vs best baseline ({best})",
                    "best episode",
                    "waiting_time",
                    "gridlock",
                    "deadlock",
                ],
                table,
            ),
        ]
        learned = [r for r in rows if r["scenario"] == name and r["training_seed"] != ""]
        below = [r for r in learned if vs_best[f"{LEARNER}_s{r['training_seed']}"]["ci95_high"] < 0]
        if learned:
            lines += [
                "",
                f"{LEARNER} below the best baseline ({best}, lowest delay_eval) with a paired 95% CI "
                f"that excludes 0 on {len(below)} of {len(learned)} training seeds.",
            ]
            evals = [r["delay_eval"] for r in learned]
            bests = [r["delay_best_episode"] for r in learned]
            lines += [
                "",
                f"{LEARNER} over {len(learned)} training seeds: "
                f"delay_eval mean {sum(evals) / len(evals):.1f}, "
                f"worst seed {max(evals):.1f}; best episode mean {sum(bests) / len(bests):.1f}, "
                f"worst seed {max(bests):.1f}.",
            ]
        ringed = [r for r in rows if r["scenario"] == name and r["deadlocked_runs"]]
        if ringed:
            counts = ", ".join(
                f"{r['controller']}{' seed ' + str(r['training_seed']) if r['training_seed'] != '' else ''} "
                f"{r['deadlocked_runs']}/{r['runs']}"
                for r in ringed
            )
            released = sum(int(r["released_runs"]) for r in ringed)
            lines += [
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
        published = RESCO_PUBLISHED.get(name)
        if published:
            lines += [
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
        logs = [study.trained[f"{name}/{LEARNER}_s{s}"].log for s in _seeds(rows, name)]
        if logs:
            figure = learning_curves({LEARNER: logs}, ["delay", "avg_queue"], out / name / "training.png")
            lines += ["", f"![{name} training]({figure.relative_to(out)})"]
    return "\n".join(lines) + "\n"


def _as_summary(p: dict) -> dict:
    return {"mean": p["mean_diff"], "ci95_low": p["ci95_low"], "ci95_high": p["ci95_high"]}


def _seeds(rows: list[dict], name: str) -> list[int]:
    return [r["training_seed"] for r in rows if r["scenario"] == name and r["training_seed"] != ""]


def benchmark(
    nets: Sequence[str],
    seeds: Sequence[int],
    out: Path,
    protocol: str = "resco",
    *,
    preset: str | Path | None = None,
    baselines: Sequence[str] = BASELINES,
    episodes: int | None = None,
    runs: int = 20,
    tune_baselines: bool = True,
    tuning_runs: int | None = None,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the benchmark (module docstring); returns the summary rows and file paths. Every
    argument and scenario is checked before anything is simulated.

    ``preset``: another learner under the protocol (a preset whose ``[env]`` keeps the
    protocol's delta, yellow, timing and teleports: an ablation); ``baselines``: the baselines
    to run (default all of :data:`BASELINES`); ``tune_baselines``: tune them first on
    ``tuning_runs`` validation runs per configuration (default: the preset's
    ``validation_runs``, as many as each of the learner's checkpoints gets)."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"--protocol: unknown protocol {protocol!r}; expected one of {sorted(PROTOCOLS)}")
    if not nets:
        raise ValueError("--net: give at least one scenario (.sumocfg, .net.xml or a generated name)")
    if not seeds or len(set(seeds)) != len(seeds) or any(not isinstance(s, int) or s < 0 for s in seeds):
        raise ValueError(f"--seeds: distinct training seeds >= 0 expected, got {list(seeds)}")
    check_count("--runs", runs, 1)
    if tuning_runs is not None:
        check_count("--tuning-runs", tuning_runs, 1)
    if episodes is not None:
        check_count("--episodes", episodes, 1)
    unknown = sorted(set(baselines) - set(BASELINES))
    if unknown:
        raise ValueError(f"--baselines: unknown {unknown}; expected some of {list(BASELINES)}")
    if REFERENCE not in baselines:
        raise ValueError(f"--baselines: the paired comparisons need {REFERENCE}; add it")
    protocol_preset = load_preset(PROTOCOLS[protocol])
    learner = load_preset(preset) if preset is not None else protocol_preset
    fixed = {k: protocol_preset.env.get(k) for k in PROTOCOL_OPTIONS}
    changed = {k: learner.env.get(k) for k in PROTOCOL_OPTIONS if learner.env.get(k) != fixed[k]}
    if changed:
        raise ValueError(
            f"--preset {learner.path}: protocol {protocol!r} fixes {fixed}; the preset changes {changed}"
        )
    out = output_folder(out)
    jobs, plans, names = plan_benchmark(learner, nets, seeds, out, runs, episodes, progress, tuple(baselines))
    runs_each = (tuning_runs or max(learner.validation_runs, 1)) if tune_baselines else 0
    tunings = []
    if tune_baselines:
        grids = {b: CITY_GRIDS[b] for b in baselines}
        if float(learner.env.get("upstream", 0.0)) <= 0:
            grids = without_upstream(grids)
        for plan, name in zip(plans, names.values(), strict=True):
            folder = out / name / "tuning"
            tunings.append(
                TuningRun(
                    plan.net,
                    None,
                    grids,
                    runs_each,
                    folder,
                    metric=learner.validation_metric,
                    env_options=learner.env,
                )
            )
    started = time.perf_counter()
    trained, failures = train_models(
        jobs,
        workers=workers,
        backend=backend,
        address=address,
        progress=progress,
        alongside=[t.evaluation for t in tunings],
    )
    for i, tuning in enumerate(tunings):
        selected = tuning.select(tuning.evaluation.finish())
        write_csv(tuning.out / "search.csv", selected.rows)
        write_json(tuning.out / "tuned.json", selected.selected)
        plans[i] = dataclasses.replace(plans[i], options=selected.selected)
    first_wall = time.perf_counter() - started
    study = evaluate_plans(  # a failed training raises here, after the tuning was written
        jobs,
        plans,
        trained,
        failures,
        env_options=learner.env,
        workers=workers,
        backend=backend,
        address=address,
        progress=progress,
    )
    study.wall_s = {
        ("training_and_tuning" if tunings else "training"): first_wall,
        **study.wall_s,
        "total": time.perf_counter() - started,
    }
    rows = [
        row
        for plan, evaluation, name in zip(plans, study.evaluations, names.values(), strict=True)
        for row in summary_rows(name, evaluation, study.trained, plan.controllers, plan.options)
    ]
    summary = write_csv(out / "summary.csv", rows, SUMMARY_COLUMNS)
    report_file = write_text(out / "report.md", report(study, names, rows, learner, out, protocol, runs_each))
    return {"rows": rows, "summary": summary, "report": report_file, "wall_s": study.wall_s}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m marl_tsc.benchmark",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--protocol", default="resco", help=f"one of {sorted(PROTOCOLS)} (default resco)")
    parser.add_argument(
        "--net", nargs="+", required=True, help="scenarios: .sumocfg / .net.xml paths or generated names"
    )
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds (default 0 1 2)"
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--episodes", type=int, default=None, help="training episodes (default: the protocol's)"
    )
    parser.add_argument("--runs", type=int, default=20, help="evaluation runs per controller (default 20)")
    parser.add_argument(
        "--preset",
        default=None,
        help="another learner under the protocol (a .toml path; default: the protocol's)",
    )
    parser.add_argument(
        "--baselines",
        nargs="+",
        default=list(BASELINES),
        help=f"baselines to run (default {' '.join(BASELINES)})",
    )
    parser.add_argument(
        "--no-tune", action="store_true", help="run the baselines with their defaults (no tuning)"
    )
    parser.add_argument(
        "--tuning-runs",
        type=int,
        default=None,
        help="validation runs per baseline configuration (default: the preset's validation_runs)",
    )
    add_arguments(parser)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        result = benchmark(
            args.net,
            args.seeds,
            args.out,
            args.protocol,
            preset=args.preset,
            baselines=args.baselines,
            episodes=args.episodes,
            runs=args.runs,
            tune_baselines=not args.no_tune,
            tuning_runs=args.tuning_runs,
            workers=args.workers,
            backend=args.backend,
            address=args.address,
            progress=not args.no_progress,
        )
    except (ValueError, TypeError, FileNotFoundError, RuntimeError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for row in result["rows"]:
        seed = f" s{row['training_seed']}" if row["training_seed"] != "" else ""
        print(f"{row['scenario']:>14} {row['controller'] + seed:>16}  delay {row['delay_eval']:7.1f} s/veh")
    print(f"\nfiles: {result['summary']}, {result['report']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
