"""Benchmark protocols on SUMO scenarios: train the learner, run every baseline, one table.

    python -m marl_tsc.benchmark --protocol resco --net A.sumocfg [B.sumocfg ...] --seeds 0 1 2 --out DIR

Protocol ``resco`` is RESCO's (Ault & Sharon, NeurIPS 2021; preset ``resco``): decisions every
10 s with the 3-s yellow inside the step (env timing ``fixed_step``; each RESCO map at its own
step and yellow, :data:`marl_tsc.protocols.RESCO_TIMING`: arterial4x4 5 s and 2 s), each scenario's own hour,
teleports off, a new SUMO seed every training episode, 100 training episodes, and the delay
metric (time loss + departure delay of every scheduled vehicle, s/veh). For every scenario the
learner (preset ``--preset``, default ``city``: the recommended learner for real cities; ``resco``
is RESCO's own setup) trains once per training seed; the baselines (max-pressure, max-wave, the
network's own programs ``fixed``, ``actuated``, longest-queue-first ``lqf``, ``delay_based``) and
the trained models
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

Everything resumes: a finished model trains no further, evaluated runs are not rerun. One more
training seed (``--seeds 0 1 2`` after ``0 1``) goes on in a finished ``--out``: only its
training and its evaluation runs run.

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
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_tsc.benchmark_plan import plan_benchmark
from marl_tsc.benchmark_report import answer, report
from marl_tsc.benchmark_summary import SUMMARY_COLUMNS, summary_rows
from marl_tsc.executor import ExecutorError, add_arguments, check_count
from marl_tsc.files import output_folder, write_csv, write_json, write_text
from marl_tsc.locks import releasing
from marl_tsc.pipeline import evaluate_plans, train_models
from marl_tsc.presets import load_preset
from marl_tsc.protocols import BASELINES, PROTOCOL_OPTIONS, PROTOCOLS, REFERENCE, RESCO_PUBLISHED
from marl_tsc.signals import as_command
from marl_tsc.tuning import CITY_GRIDS, TuningRun, without_upstream

__all__ = ["BASELINES", "RESCO_PUBLISHED", "SUMMARY_COLUMNS", "benchmark", "main", "plan_benchmark"]


@releasing
def benchmark(
    nets: Sequence[str],
    seeds: Sequence[int],
    out: Path,
    protocol: str = "resco",
    *,
    preset: str | Path = "city",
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

    ``preset``: the learner (default ``city``, the recommended learner for real cities): a
    preset whose ``[env]`` keeps the protocol's delta, yellow, timing and teleports;
    ``baselines``: the baselines to run (default all of :data:`BASELINES`); ``tune_baselines``:
    tune them first on ``tuning_runs`` validation runs per configuration (default: the preset's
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
    learner = load_preset(preset)
    fixed = {k: protocol_preset.env.get(k) for k in PROTOCOL_OPTIONS}
    changed = {k: learner.env.get(k) for k in PROTOCOL_OPTIONS if learner.env.get(k) != fixed[k]}
    if changed:
        raise ValueError(
            f"--preset {learner.path}: protocol {protocol!r} fixes {fixed}; the preset changes {changed}"
        )
    out = output_folder(out)
    jobs, plans, names = plan_benchmark(
        learner, nets, seeds, out, runs, episodes, progress, tuple(baselines), protocol
    )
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
                    plan.demands,
                    grids,
                    runs_each,
                    folder,
                    metric=learner.validation_metric,
                    env_options={**learner.env, **plan.env_options},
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
    return {
        "rows": rows,
        "summary": summary,
        "report": report_file,
        "answer": answer(study, names, rows),
        "wall_s": study.wall_s,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc benchmark",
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
        default="city",
        help="the learner: a preset name or .toml path (default city; resco: RESCO's own setup)",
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
    except (ValueError, TypeError, OSError, RuntimeError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for row in result["rows"]:
        seed = f" s{row['training_seed']}" if row["training_seed"] != "" else ""
        print(f"{row['scenario']:>14} {row['controller'] + seed:>16}  delay {row['delay_eval']:7.1f} s/veh")
    print("\n" + "\n".join(result["answer"][4:]))  # the answer's table
    print(f"\nfiles: {result['summary']}, {result['report']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(as_command(main))
