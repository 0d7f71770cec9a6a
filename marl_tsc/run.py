"""Train shared-weight DQN agents on a network and compare them with the baselines.

    python -m marl_tsc.run --net grid3x3                  # also arterial5, single, mixed, gridRxC
    python -m marl_tsc.run --net arterial5 --demand P3 --episodes 50 --runs 30
    python -m marl_tsc.run --net ../shared/scenarios/cologne3/cologne3.sumocfg   # any SUMO scenario
    python -m marl_tsc.run --net city.net.xml --routes a.rou.xml b.rou.xml

Every signalised junction is an agent; all agents share one Q-network (one batched forward pass
per decision step, all transitions in one replay: independent learners). After training, the
greedy agents (label ``dqn``) and the baselines (max-pressure, fixed-time, green-wave fixed-time on networks
with more than one junction, actuated, delay_based) run on the same evaluation seeds (common
random numbers). A ``.sumocfg`` brings its own routes and its begin / end window; junctions
without the paper's layout choose among their own program's green phases (action masks pad the
shared network), and ``fixed`` runs the network's own programs. Output under ``--out`` (default
``results/run/{net}__{demand}__{seed}``, ``{stem}__{seed}`` for a file):
``model.pt`` (checkpoint, resumable; ``model.best.pt`` the validation-selected model),
``training.csv``, ``training.png``, ``tensorboard/``, and
the evaluation files of :mod:`marl_tsc.evaluate` in ``eval/`` (episodes, summary with 95% CIs,
paired differences against max-pressure, box plots, report).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_tsc import scenario as scenarios
from marl_tsc.env import TrafficSignalEnv
from marl_tsc.evaluation import EVALUATION_SEED
from marl_tsc.executor import ExecutorError, add_arguments, check_count
from marl_tsc.files import output_folder
from marl_tsc.locks import releasing
from marl_tsc.pipeline import EvaluationPlan, ModelJob, run_study, training_config
from marl_tsc.plots import learning_curves
from marl_tsc.presets import load_preset
from marl_tsc.signal import is_paper_layout
from marl_tsc.signals import as_command
from marl_tsc.sim import SimulationError, gui_binary
from marl_tsc.tables import summary_table
from marl_tsc.watch import watch

COMPARED_WITH = ("max_pressure", "fixed", "green_wave", "actuated", "delay_based")
"""the baselines ``run`` compares its model with (green_wave only on networks of the paper's junctions);
the registry's full list is :data:`marl_tsc.controllers.BASELINES`"""
MODEL = "dqn"  # the trained model's label in the tables


@releasing
def run(
    net: str,
    demand: str | None = "P1",
    episodes: int = 10,
    runs: int = 10,
    seed: int = 0,
    out: Path | None = None,
    preset: str = "robust",
    workers: int | None = None,
    horizon: int | None = None,
    observation: str | None = None,
    progress: bool = True,
    route_files: Sequence[str] = (),
    actors: int = 0,
    backend: str = "local",
    address: str | None = None,
) -> dict[str, Any]:
    """Train, evaluate and report; returns the evaluation summary rows and file paths.

    Every argument is checked before anything is simulated."""
    for name, value, low in (("--episodes", episodes, 1), ("--runs", runs, 1), ("--actors", actors, 0)):
        check_count(name, value, low)
    if workers is not None:
        check_count("--workers", workers, 1)
    spec = load_preset(preset)
    overrides = {"horizon": horizon, "observation": observation}
    env_options = {**spec.env, **{k: v for k, v in overrides.items() if v is not None}}
    routes = [str(r) for r in route_files]
    probe = TrafficSignalEnv(net=net, demand=demand, route_files=routes or None, **env_options)
    label = probe.scenario.name.replace("/", "__")  # "grid3x3/P1", or a file's stem
    out = output_folder(out or Path("results") / "run" / f"{label}__{seed}")
    paper_layout = all(is_paper_layout(j) for j in probe.network.junctions.values())
    baselines = [
        b for b in COMPARED_WITH if b != "green_wave" or (len(probe.possible_agents) > 1 and paper_layout)
    ]
    demands = [demand] if scenarios.is_named(net) else (routes or None)
    config = training_config(
        spec,
        net,
        demand,
        seed,
        out / "model.pt",
        episodes=episodes,
        route_files=routes,
        env_options=env_options,
        tensorboard=out / "tensorboard",
        progress=progress,
        actors=actors,
        backend=backend,
        address=address,
    )
    plan = EvaluationPlan(net, demands, (MODEL, *baselines), runs, out / "eval", reference="max_pressure")
    study = run_study(
        [ModelJob(MODEL, config, out / "training.csv")],
        [plan],
        env_options=env_options,
        workers=workers,
        train_workers=1,
        backend=backend,
        address=address,
        train_backend="local",  # in this process, as its rollout actors expect
        progress=progress,
    )
    trained = study.trained[MODEL]
    learning_curves({probe.scenario.name: [trained.log]}, ["avg_queue", "avg_wait"], out / "training.png")
    evaluation = study.evaluations[0]
    return {
        "controllers": [MODEL, *baselines],
        "summary": evaluation.summary,
        "paired": evaluation.paired,
        "failures": evaluation.failures,
        "out": out,
        "wall_s": study.wall_s,
        "agents": len(probe.possible_agents),
        "demands": list(dict.fromkeys(s["demand"] for s in evaluation.summary)),
        "episodes": len(trained.log),
        "model": trained.model,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc run",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--net", default="grid3x3", help="single, mixed, arterialN, gridRxC, or a .sumocfg / .net.xml path"
    )
    parser.add_argument(
        "--demand", default=None, help="traffic pattern P1..P4 of a named network (default P1)"
    )
    parser.add_argument(
        "--routes", nargs="+", default=[], help="route files: the demand of a .net.xml (replace a .sumocfg's)"
    )
    parser.add_argument("--episodes", type=int, default=10, help="training episodes (default 10)")
    parser.add_argument("--runs", type=int, default=10, help="evaluation runs per controller (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="experiment seed")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--preset", default="robust", help="preset name or .toml path (default robust)")
    add_arguments(parser)
    parser.add_argument(
        "--actors",
        type=int,
        default=0,
        help="training env processes (default 0: one env, in a new process every episode)",
    )
    parser.add_argument("--horizon", type=int, default=None, help="episode length in s (default: preset's)")
    parser.add_argument("--observation", default=None, help="observation name (default: preset's)")
    parser.add_argument(
        "--gui", action="store_true", help="after evaluating, watch the trained agents in sumo-gui"
    )
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    demand = args.demand or ("P1" if scenarios.is_named(args.net) else None)
    if args.gui:
        try:
            gui_binary()  # no display or no sumo-gui: say so before training, not after
        except SimulationError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    try:
        result = run(
            args.net,
            demand,
            args.episodes,
            args.runs,
            args.seed,
            args.out,
            args.preset,
            args.workers,
            args.horizon,
            args.observation,
            not args.no_progress,
            args.routes,
            args.actors,
            args.backend,
            args.address,
        )
    except (ValueError, TypeError, OSError, RuntimeError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(
        f"\n{args.net} / {', '.join(result['demands'])}: {result['agents']} agents, "
        f"{result['episodes']} training episodes, "
        f"{args.runs} evaluation runs (mean [95% CI])"
    )
    labels = list(dict.fromkeys(s["demand"] for s in result["summary"]))
    for metric in ("avg_queue", "avg_wait", "delay"):
        print(f"\n{metric}\n" + summary_table(result["summary"], result["controllers"], labels, metric))
    if args.gui:
        try:
            watch(checkpoint=result["model"], seed=EVALUATION_SEED)
        except SimulationError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    print(
        f"\nfiles: {result['out']}  (training {result['wall_s']['training']:.0f} s, "
        f"evaluation {result['wall_s']['evaluation']:.0f} s)"
    )
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    raise SystemExit(as_command(main))
