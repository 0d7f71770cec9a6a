"""Experiment sweeps: one TOML file names networks, demands, controllers, training seeds and
evaluation runs; every combination becomes tasks for the executor (local pool or Ray).

    python -m marl_tsc.sweep experiments/sweeps/example.toml                 # local process pool
    python -m marl_tsc.sweep experiments/sweeps/example.toml --backend ray   # Ray (local or cluster)

Config keys (top level; all but ``nets`` optional)::

    nets = ["single", "arterial3"]     # names, .sumocfg or .net.xml paths
    demands = ["P1", "P3"]             # per named net (default P1..P4); a .sumocfg uses its own
    controllers = ["max_pressure", "fixed", "dqn"]   # "dqn": one model per (net, demand, seed)
    train_seeds = [0, 1]               # experiment seeds of the DQN models
    preset = "robust"                  # the DQN preset (env options and hyper-parameters)
    episodes = 50                      # training episodes (default: the preset's)
    runs = 20                          # evaluation runs per controller and demand
    eval_seed = 100000                 # SUMO seed of run 0 (run r: eval_seed + r)
    [env]                              # env option overrides for training and evaluation
    horizon = 900

Stages: (1) train every DQN model (``models/{net}__{demand}__s{seed}.pt``, TensorBoard scalars in
``tensorboard/{net}__{demand}__s{seed}/``; a finished model is
skipped, an interrupted one resumes from its checkpoint); (2) evaluate every (net, demand) with
every controller on the same seeds (``eval/{net}__{demand}/``: episodes.csv streamed as episodes
finish, summary with 95% CIs, report). Re-running a sweep skips finished work. A failed task is
retried once, then reported in ``sweep.md`` and by a non-zero exit code.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from marl_tsc import scenario as scenarios
from marl_tsc.controllers import CONTROLLERS
from marl_tsc.evaluation import EVALUATION_SEED
from marl_tsc.executor import ExecutorError, add_arguments
from marl_tsc.files import output_folder, read_toml, write_csv, write_json, write_text
from marl_tsc.locks import releasing
from marl_tsc.metrics import GRIDLOCK_QUEUE, gridlocked
from marl_tsc.pipeline import LEARNED, EvaluationPlan, ModelJob, run_study, training_config
from marl_tsc.presets import load_preset
from marl_tsc.signals import as_command
from marl_tsc.tables import markdown_table, mean_ci


@dataclass(frozen=True)
class SweepConfig:
    """A parsed sweep file (see the module docstring for the keys)."""

    nets: tuple[str, ...]
    demands: tuple[str, ...] = ()
    controllers: tuple[str, ...] = ("max_pressure", "fixed", "actuated", "delay_based")
    train_seeds: tuple[int, ...] = (0,)
    preset: str = "robust"
    episodes: int | None = None
    runs: int = 10
    eval_seed: int = EVALUATION_SEED
    env: dict = field(default_factory=dict)


def load_sweep(path: Path) -> SweepConfig:
    """Read and check a sweep file; ValueError naming the file and the bad key or value."""
    path = Path(path)
    data = read_toml(path)
    allowed = set(SweepConfig.__dataclass_fields__)
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; expected some of {sorted(allowed)}")
    if "nets" not in data:
        raise ValueError(f"{path}: 'nets' is required (a list of network names or paths)")
    lists = {"nets": str, "demands": str, "controllers": str, "train_seeds": int}
    for key, kind in lists.items():
        if key in data:
            value = data[key]
            if not isinstance(value, list) or not value or not all(isinstance(v, kind) for v in value):
                raise ValueError(
                    f"{path}: {key!r} must be a non-empty list of {kind.__name__}, got {value!r}"
                )
            data[key] = tuple(value)
    for key in ("runs", "episodes", "eval_seed"):
        if key in data and (not isinstance(data[key], int) or data[key] < (0 if key == "eval_seed" else 1)):
            raise ValueError(f"{path}: {key!r} must be a positive int, got {data[key]!r}")
    if "env" in data and not isinstance(data["env"], dict):
        raise ValueError(f"{path}: [env] must be a table of env options")
    config = SweepConfig(**data)
    bad = [c for c in config.controllers if c not in CONTROLLERS]
    if bad:
        raise ValueError(f"{path}: unknown controller(s) {bad}; expected some of {list(CONTROLLERS)}")
    load_preset(config.preset)  # names a bad preset now, not after training started
    return config


def _groups(config: SweepConfig) -> list[tuple[str, scenarios.Demand, str]]:
    """(net, demand, label) per evaluated scenario."""
    groups = []
    for net in config.nets:
        if not (scenarios.is_named(net) or scenarios.is_config(net)):
            raise ValueError(f"sweep net {net!r}: expected a network name or a .sumocfg path")
        for demand in scenarios.demands_of(net, list(config.demands) if scenarios.is_named(net) else None):
            label = f"{net}__{demand.label}" if scenarios.is_named(net) else demand.label
            groups.append((net, demand, label))
    return groups


def model_label(seed: int) -> str:
    """Label of a scenario's model with training seed ``seed`` in its evaluation: ``dqn_s0``."""
    return f"{LEARNED}_s{seed}"


@releasing
def run_sweep(
    config: SweepConfig,
    out: Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) a sweep into ``out``; returns the evaluation summaries and failures."""
    spec = load_preset(config.preset)
    out = output_folder(out)
    env_options = {**spec.env, **config.env}
    groups = _groups(config)
    write_json(out / "sweep.json", asdict(config))
    learned = LEARNED in config.controllers
    baselines = tuple(c for c in config.controllers if c != LEARNED)
    jobs, plans = [], []
    for net, demand, label in groups:
        seeds = config.train_seeds if learned else ()
        for seed in seeds:
            checkpoint = out / "models" / f"{label}__s{seed}.pt"
            train = training_config(
                spec,
                net,
                demand.pattern,
                seed,
                checkpoint,
                episodes=config.episodes,
                route_files=demand.route_files,
                env_options=config.env,
                tensorboard=out / "tensorboard" / f"{label}__s{seed}",
            )
            jobs.append(ModelJob(f"{label}__s{seed}", train))
        models = {model_label(seed): f"{label}__s{seed}" for seed in seeds}
        controllers = (*baselines, *models)
        plans.append(
            EvaluationPlan(
                net,
                (demand.label,) if scenarios.is_named(net) else None,
                controllers,
                config.runs,
                out / "eval" / label,
                reference=controllers[0],
                seed=config.eval_seed,
                models=models,
            )
        )
    study = run_study(
        jobs,
        plans,
        env_options=env_options,
        workers=workers,
        backend=backend,
        address=address,
        progress=progress,
        strict=False,
    )
    results = []
    for (_, _, label), evaluation in zip(groups, study.evaluations, strict=True):
        results += [{"scenario": label, **row} for row in evaluation.summary]
    write_csv(out / "summary.csv", results)
    if over_seeds(results):
        write_csv(out / "over_seeds.csv", over_seeds(results))
    trained = sum(1 for model in study.trained.values() if model.trained_now)
    write_text(out / "sweep.md", _report(config, results, study.failures, study.wall_s, trained, backend))
    return {"summary": results, "failures": study.failures, "wall_s": study.wall_s, "trained": trained}


def _report(
    config: SweepConfig, rows: list[dict], failures: list[dict], wall: dict, trained: int, backend: str
) -> str:
    lines = [
        "# Sweep",
        "",
        f"{len(config.nets)} network(s), controllers {list(config.controllers)}, training seeds "
        f"{list(config.train_seeds)}, {config.runs} evaluation runs; backend {backend}; "
        f"{trained} model(s) trained now; {wall['total']:.0f} s (training {wall['training']:.0f} s).",
        "",
    ]
    cell = {(r["scenario"], r["controller"], r["metric"]): r for r in rows}
    metrics = ("avg_queue", "avg_wait", "delay")
    table = [
        [scenario, controller, *(mean_ci(cell.get((scenario, controller, m))) for m in metrics)]
        for scenario, controller in dict.fromkeys((r["scenario"], r["controller"]) for r in rows)
    ]
    lines.append(markdown_table(["scenario", "controller", *metrics], table))
    lines += _over_seeds(rows)
    lines += ["", f"## Failed tasks (after retries): {len(failures)}", ""]
    lines += [f"- {f['task']}: {f['error']}" for f in failures] or ["none"]
    return "\n".join(lines) + "\n"


def over_seeds(rows: list[dict]) -> list[dict]:
    """Per scenario and metric, the trained models (``dqn_s{seed}``) across training seeds: mean
    of the seeds' means, spread (std over seeds), best and worst seed, gridlocked seeds."""
    out = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        for metric in ("avg_queue", "avg_wait", "delay"):
            per_seed = {
                r["controller"]: r["mean"]
                for r in rows
                if r["scenario"] == scenario and r["metric"] == metric and r["controller"].startswith("dqn_s")
            }
            if not per_seed:
                continue
            values = list(per_seed.values())
            worst = max(per_seed, key=per_seed.get)
            queues = [
                r["mean"]
                for r in rows
                if r["scenario"] == scenario and r["metric"] == "avg_queue" and r["controller"] in per_seed
            ]
            mean = sum(values) / len(values)
            std = (sum((v - mean) ** 2 for v in values) / max(1, len(values) - 1)) ** 0.5
            out.append(
                {
                    "scenario": scenario,
                    "metric": metric,
                    "seeds": len(values),
                    "mean": mean,
                    "std": std,
                    "best": min(values),
                    "worst": max(values),
                    "worst_seed": worst,
                    "gridlocked": sum(gridlocked(q) for q in queues),
                }
            )
    return out


def _over_seeds(rows: list[dict]) -> list[str]:
    summary = over_seeds(rows)
    if not summary:
        return []
    lines = [
        "",
        f"## Over training seeds (gridlocked: mean avg_queue > {GRIDLOCK_QUEUE:g} veh/lane)",
        "",
    ]
    header = ["scenario", "metric", "seeds", "mean over seeds", "std over seeds", "best", "worst (seed)"]
    table = [
        [r["scenario"], r["metric"], r["seeds"], f"{r['mean']:.2f}", f"{r['std']:.2f}", f"{r['best']:.2f}",
         f"{r['worst']:.2f} ({r['worst_seed']})", r["gridlocked"]]
        for r in summary
    ]  # fmt: skip
    return [*lines, markdown_table([*header, "gridlocked"], table)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc sweep",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("config", type=Path, help="sweep TOML file")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default results/sweeps/<name>)"
    )
    add_arguments(parser)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        config = load_sweep(args.config)
        out = args.out or Path("results") / "sweeps" / args.config.stem
        result = run_sweep(
            config,
            out,
            backend=args.backend,
            workers=args.workers,
            address=args.address,
            progress=not args.no_progress,
        )
    except (ValueError, TypeError, OSError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print((out / "sweep.md").read_text())
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    raise SystemExit(as_command(main))
