"""Evaluate controllers with common random numbers: one loop for every controller.

    python -m marl_tsc.evaluate --net single --demand P1 P2 P3 P4 \\
        --controllers fixed actuated delay_based max_pressure lqf random --runs 100 --out results/eval

Run r of every controller uses SUMO seed ``seed + r``, so all controllers see identical arrivals.
Episodes run in parallel processes (one libsumo simulation each). Output in ``--out``:

- ``episodes.csv``: one row per episode, appended as episodes finish; an interrupted evaluation
  keeps its finished rows and a re-run with the same ``--out`` skips them;
- ``summary.csv``: per (controller, demand, metric): n, mean, std, median, quartiles, 95% CI;
- ``paired.csv``: per controller, the paired difference to ``--reference`` on the same seeds;
- ``box_{metric}.png``: box plots in the manner of the paper's Fig. 5;
- ``report.md``: the tables in Markdown.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from marl_tsc import scenario as scenarios
from marl_tsc.controllers import BASELINES, CONTROLLERS, Controller, ControllerError, make_controller
from marl_tsc.executor import ExecutorError, Outcome, add_arguments, make_executor
from marl_tsc.files import write_csv, write_json, write_text
from marl_tsc.seeds import EVALUATION_BASE
from marl_tsc.stats import paired, summarize

METRICS = (
    "avg_queue",
    "avg_wait",
    "time_loss",
    "delay",
    "throughput",
    "final_queue",
    "teleports",
    "collisions",
)
PLOT_METRICS = ("avg_queue", "avg_wait", "time_loss", "delay")
KEY = ("controller", "demand", "run", "seed")
EVALUATION_SEED = EVALUATION_BASE  # run r uses EVALUATION_SEED + r (marl_tsc.seeds)


def run_episode(env: Any, controller: Controller, seed: int) -> dict[str, float]:
    """The evaluation loop shared by every controller: one episode, returns its metrics."""
    controller.check(env)
    observations, infos = env.reset(seed=seed)
    controller.reset(env, seed)
    while env.agents:
        observations, _, _, _, infos = env.step(controller.act(observations, infos))
    return next(iter(infos.values()))["episode"]


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run in a worker: everything is plain data, so it pickles."""

    controller: str
    demand: str
    run: int
    seed: int
    net: str
    route_files: tuple[str, ...]
    env_options: dict = field(default_factory=dict, hash=False)
    controller_options: dict = field(default_factory=dict, hash=False)


_controllers: dict[str, Controller] = {}  # per worker process: built once, reset every episode


def episode_task(task: EpisodeTask) -> dict[str, Any]:
    """Worker entry point: build the controller and env, run one episode, return its row.

    Controllers are cached per process (a learned one loads its checkpoint once); every episode
    starts with ``controller.reset(env, seed)``, so nothing carries over between episodes."""
    from marl_tsc.env import TrafficSignalEnv

    start = time.perf_counter()
    key = json.dumps([task.controller, task.controller_options], sort_keys=True, default=str)
    if key not in _controllers:
        _controllers[key] = make_controller(task.controller, **task.controller_options)
    controller = _controllers[key]
    demand = None if task.route_files else task.demand
    route_files = list(task.route_files) or None
    env = TrafficSignalEnv(net=task.net, demand=demand, route_files=route_files, **task.env_options)
    try:
        metrics = run_episode(env, controller, task.seed)
    finally:
        env.close()
    row = {k: getattr(task, k) for k in KEY}
    return {**row, **{m: metrics[m] for m in METRICS}, "wall_s": time.perf_counter() - start}


def plan(
    net: str,
    demands: Sequence[str],
    controllers: Sequence[str],
    runs: int,
    seed: int = EVALUATION_SEED,
    env_options: dict | None = None,
    controller_options: dict[str, dict] | None = None,
) -> list[EpisodeTask]:
    """Check every (controller, demand) before anything runs; return the episode tasks."""
    from marl_tsc.env import TrafficSignalEnv

    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    env_options = dict(env_options or {})
    controller_options = controller_options or {}
    unknown = [
        c for c in controllers if c not in CONTROLLERS and "controller" not in controller_options.get(c, {})
    ]
    if unknown:
        raise ControllerError(f"unknown controller(s) {unknown}; expected some of {list(CONTROLLERS)}")
    named = scenarios.is_named(net)
    tasks = []
    for demand in demands if demands else default_demands(net):
        # a named network takes demand names, a .sumocfg its own routes (labelled by its name),
        # a .net.xml (or a .sumocfg whose routes are replaced) route files as its demands
        own = scenarios.is_config(net) and not str(demand).endswith(".xml")
        routes = () if named or own else (str(demand),)
        label = demand if named or own else Path(demand).name.removesuffix(".rou.xml")
        env_args = {
            "net": net,
            "demand": demand if named or own else None,
            "route_files": list(routes) or None,
        }
        scenario = scenarios.resolve(net, env_args["demand"], env_args["route_files"])
        for name in controllers:
            controller = make_controller(name, **controller_options.get(name, {}))
            probe = TrafficSignalEnv(**env_args, **env_options)
            options = {**env_options, **controller.env_options(probe.network, scenario.route_files)}
            controller.check(TrafficSignalEnv(**env_args, **options))
            for run in range(runs):
                task = EpisodeTask(
                    name, label, run, seed + run, str(net), routes, options, controller_options.get(name, {})
                )
                tasks.append(task)
    return tasks


def default_demands(net: str) -> list[str]:
    """The demands evaluated when none are given: P1-P4 on named networks, the routes of a
    ``.sumocfg`` (labelled by its name); a ``.net.xml`` has none (ValueError)."""
    if scenarios.is_named(net):
        return list(scenarios.PATTERNS)
    if scenarios.is_config(net):
        return [Path(net).name.removesuffix(".sumocfg")]
    raise ValueError(f"net {net!r} is a .net.xml: give its route files as demands (--demand a.rou.xml)")


def _read_rows(path: Path) -> list[dict]:
    """Finished rows of an earlier run; a partly written last line is dropped."""
    if not path.exists():
        return []
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    columns = [*KEY, *METRICS, "wall_s"]
    good = []
    for row in rows:
        try:
            good.append(
                {
                    **{k: row[k] for k in ("controller", "demand")},
                    **{k: int(row[k]) for k in ("run", "seed")},
                    **{k: float(row[k]) for k in (*METRICS, "wall_s")},
                }
            )
        except (KeyError, TypeError, ValueError):
            continue
    if len(good) != len(rows) or (rows and list(rows[0]) != columns):
        write_csv(path, good, columns)
    return good


@dataclass
class Evaluation:
    """What :func:`evaluate` produced."""

    rows: list[dict]
    summary: list[dict]
    paired: list[dict]
    failures: list[Outcome]
    files: dict[str, Path]
    wall_s: float
    ran: int


def evaluate(
    net: str,
    demands: Sequence[str],
    controllers: Sequence[str],
    runs: int,
    out: Path,
    *,
    workers: int | None = None,
    seed: int = EVALUATION_SEED,
    reference: str | None = "delay_based",
    env_options: dict | None = None,
    controller_options: dict[str, dict] | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
) -> Evaluation:
    """Run (or resume) an evaluation into ``out``; see the module docstring for the files.

    ``backend`` / ``address`` choose the executor (:func:`marl_tsc.executor.make_executor`);
    the results do not depend on it: every episode's seed is fixed by its run number."""
    started = time.perf_counter()
    out = Path(out)
    tasks = plan(net, demands, controllers, runs, seed, env_options, controller_options)
    executor = make_executor(backend, workers, address) if tasks else None
    config = {
        "net": str(net),
        "seed": seed,
        "env_options": env_options or {},
        "controller_options": controller_options or {},
    }
    config_path = out / "config.json"
    if config_path.exists():
        previous = json.loads(config_path.read_text())
        if previous != json.loads(json.dumps(config)):
            raise ValueError(
                f"{out} holds an evaluation with another configuration ({previous}); "
                "use a new --out or delete the folder"
            )
    out.mkdir(parents=True, exist_ok=True)
    write_json(config_path, config)

    episodes = out / "episodes.csv"
    rows = _read_rows(episodes)
    done = {tuple(str(r[k]) for k in KEY) for r in rows}
    todo = [t for t in tasks if tuple(str(getattr(t, k)) for k in KEY) not in done]
    failures: list[Outcome] = []
    columns = [*KEY, *METRICS, "wall_s"]
    new_file = not episodes.exists()
    with episodes.open("a", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        if new_file:
            writer.writeheader()
            handle.flush()
        bar = _progress(len(todo), progress)
        for outcome in executor.run(episode_task, todo) if todo else ():
            if outcome.error is None:
                writer.writerow(outcome.result)
                handle.flush()
                rows.append(outcome.result)
            else:
                failures.append(outcome)
                print(f"failed: {asdict(outcome.task)}: {outcome.error}", file=sys.stderr)
            bar.update(1)
        bar.close()

    wanted = {tuple(str(getattr(t, k)) for k in KEY) for t in tasks}
    rows = [r for r in rows if tuple(str(r[k]) for k in KEY) in wanted]
    summary = summarize(rows, METRICS, by=("controller", "demand"))
    comparison = paired(rows, METRICS, reference) if reference in controllers else []
    files = {
        "episodes": episodes,
        "summary": write_csv(out / "summary.csv", summary),
        "paired": write_csv(out / "paired.csv", comparison) if comparison else None,
    }
    demand_labels = list(dict.fromkeys(r["demand"] for r in rows))
    if rows:
        from marl_tsc.plots import box_plots

        for metric in PLOT_METRICS:
            files[f"box_{metric}"] = box_plots(
                rows, metric, list(controllers), demand_labels, out / f"box_{metric}.png"
            )
    wall = time.perf_counter() - started
    files["report"] = write_text(
        out / "report.md", report(summary, comparison, controllers, demand_labels, len(todo), wall, failures)
    )
    return Evaluation(
        rows, summary, comparison, failures, {k: v for k, v in files.items() if v}, wall, len(todo)
    )


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="episodes", unit="ep", disable=not enabled or total == 0, file=sys.stderr)


def summary_table(
    summary: list[dict], controllers: Sequence[str], demands: Sequence[str], metric: str
) -> str:
    """Markdown table: mean [95% CI] of ``metric`` per controller (rows) and demand (columns)."""
    cell = {(s["controller"], s["demand"]): s for s in summary if s["metric"] == metric}
    lines = ["| controller | " + " | ".join(demands) + " |", "|---" * (len(demands) + 1) + "|"]
    for c in controllers:
        values = []
        for d in demands:
            s = cell.get((c, d))
            values.append(f"{s['mean']:.2f} [{s['ci95_low']:.2f}, {s['ci95_high']:.2f}]" if s else "-")
        lines.append(f"| {c} | " + " | ".join(values) + " |")
    return "\n".join(lines)


def report(
    summary: list[dict],
    comparison: list[dict],
    controllers: Sequence[str],
    demands: Sequence[str],
    ran: int,
    wall_s: float,
    failures: list[Outcome],
) -> str:
    """The Markdown report of an evaluation."""
    parts = ["# Evaluation", "", f"Episodes run now: {ran}; wall time {wall_s:.1f} s.", ""]
    for metric in PLOT_METRICS:
        parts += [f"## {metric}: mean [95% CI]", "", summary_table(summary, controllers, demands, metric), ""]
        parts += [f"![{metric}](box_{metric}.png)", ""]
    if comparison:
        reference = comparison[0]["reference"]
        parts += [
            f"## Paired against {reference} (same seeds)",
            "",
            "Improvement = 100 x (reference - controller) / reference; positive is better.",
            "",
            "| controller | demand | metric | mean diff [95% CI] | improvement % |",
            "|---|---|---|---|---|",
        ]
        for p in comparison:
            if p["metric"] in PLOT_METRICS:
                parts.append(
                    f"| {p['controller']} | {p['demand']} | {p['metric']} | {p['mean_diff']:.2f} "
                    f"[{p['ci95_low']:.2f}, {p['ci95_high']:.2f}] | {p['improvement_pct']:.1f} |"
                )
        parts.append("")
    if failures:
        parts += ["## Failed episodes", ""] + [f"- {asdict(f.task)}: {f.error}" for f in failures] + [""]
    return "\n".join(parts)


def _controller_options(pairs: Sequence[str]) -> dict[str, dict]:
    options: dict[str, dict] = {}
    for pair in pairs:
        try:
            target, value = pair.split("=", 1)
            controller, key = target.split(".", 1)
            parsed: Any = json.loads(value)
        except ValueError as err:
            raise SystemExit(
                f"--set expects CONTROLLER.OPTION=VALUE (e.g. actuated.max_green=45), got {pair!r}"
            ) from err
        options.setdefault(controller, {})[key] = tuple(parsed) if isinstance(parsed, list) else parsed
    return options


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m marl_tsc.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--net", default="single", help="network name, .sumocfg or .net.xml path (default: single)"
    )
    parser.add_argument(
        "--demand",
        nargs="+",
        default=None,
        help="demand names (default P1..P4 for named networks, a .sumocfg's own routes) or route "
        "files for a .net.xml",
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=list(BASELINES),
        help=f"controllers to compare (default: the baselines {list(BASELINES)})",
    )
    parser.add_argument("--runs", type=int, default=100, help="episodes per controller and demand")
    parser.add_argument(
        "--seed", type=int, default=EVALUATION_SEED, help="SUMO seed of run 0 (run r: seed + r)"
    )
    parser.add_argument("--out", type=Path, default=Path("results/eval"), help="output folder")
    add_arguments(parser)
    parser.add_argument("--reference", default="delay_based", help="controller for paired differences")
    parser.add_argument(
        "--horizon", type=int, default=None, help="episode length, s (default: 1800, a .sumocfg's window)"
    )
    parser.add_argument("--delta", type=int, default=10, help="green extension per decision, s")
    parser.add_argument("--yellow", type=int, default=3, help="yellow time, s")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="CONTROLLER.OPTION=VALUE",
        help="controller option, e.g. actuated.max_green=45 (repeatable)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    env_options = {"horizon": args.horizon, "delta": args.delta, "yellow": args.yellow}
    try:
        result = evaluate(
            args.net,
            args.demand,
            args.controllers,
            args.runs,
            args.out,
            workers=args.workers,
            seed=args.seed,
            reference=args.reference,
            env_options=env_options,
            controller_options=_controller_options(args.set),
            progress=not args.no_progress,
            backend=args.backend,
            address=args.address,
        )
    except (ValueError, TypeError, FileNotFoundError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    demands = list(dict.fromkeys(r["demand"] for r in result.rows))
    for metric in ("avg_queue", "avg_wait", "delay"):
        print(
            f"\n{metric}: mean [95% CI]\n" + summary_table(result.summary, args.controllers, demands, metric)
        )
    print(f"\n{len(result.rows)} episodes in {args.out} ({result.ran} run now, {result.wall_s:.1f} s)")
    if result.failures:
        print(f"{len(result.failures)} episode(s) failed; see {result.files['report']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
