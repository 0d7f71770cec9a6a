"""Evaluate controllers with common random numbers: one loop for every controller.

:func:`evaluate` runs every (controller, demand) for ``runs`` episodes; run r of every controller
uses SUMO seed ``seed + r``, so all controllers see identical arrivals. Episodes run in parallel
processes (one libsumo simulation each) through :func:`marl_tsc.episode.run_episode`. Output in
``out`` (the CLI is :mod:`marl_tsc.evaluate`):

- ``episodes.csv``: one row per episode, appended as episodes finish; an interrupted evaluation
  keeps its finished rows and a re-run with the same ``out`` skips them. A learned controller's
  rows carry the hash of its checkpoint (column ``model``), so a retrained model is evaluated
  anew and never scored with an older model's rows;
- ``summary.csv``: per (controller, demand, metric): n, mean, std, median, quartiles, 95% CI;
- ``paired.csv``: per controller, the paired difference to ``reference`` on the same seeds;
- ``box_{metric}.png``: box plots in the manner of the paper's Fig. 5;
- ``report.md``: the tables in Markdown.

:func:`validate` scores a learner's greedy policy on validation seeds for model selection.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from marl_tsc import scenario as scenarios
from marl_tsc.controllers import CONTROLLERS, Controller, ControllerError, DQNController, make_controller
from marl_tsc.env import TrafficSignalEnv
from marl_tsc.episode import run_episode
from marl_tsc.evaluation_files import (
    COLUMNS,
    KEY,
    METRICS,
    PLOT_METRICS,
    drop_other_models,
    merged_config,
    read_rows,
    report,
)
from marl_tsc.executor import Outcome, make_executor
from marl_tsc.files import output_folder, write_csv, write_json, write_text
from marl_tsc.isolation import in_fresh_simulator
from marl_tsc.locks import releasing
from marl_tsc.plots import box_plots
from marl_tsc.seeds import EVALUATION_BASE, validation_seed
from marl_tsc.stats import paired, summarize

EVALUATION_SEED = EVALUATION_BASE  # run r uses EVALUATION_SEED + r (marl_tsc.seeds)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run in a worker: everything is plain data, so it pickles.

    ``demand`` is the demand's label; ``pattern`` and ``route_files`` are what the env is given
    (:class:`marl_tsc.scenario.Demand`). ``model``: the checkpoint hash of a learned controller
    ("" for the others)."""

    controller: str
    demand: str
    run: int
    seed: int
    net: str
    pattern: str | None
    route_files: tuple[str, ...]
    env_options: dict = field(default_factory=dict, hash=False)
    controller_options: dict = field(default_factory=dict, hash=False)
    model: str = ""

    def env_kwargs(self) -> dict[str, Any]:
        """The arguments of the :class:`~marl_tsc.env.TrafficSignalEnv` this episode runs in."""
        return {
            "net": self.net,
            "demand": self.pattern,
            "route_files": list(self.route_files) or None,
            **self.env_options,
        }


_controllers: dict[str, Controller] = {}  # per worker process: built once, reset every episode


def episode_task(task: EpisodeTask) -> dict[str, Any]:
    """Worker entry point: build the controller and env, run one episode, return its row.

    Controllers are cached per process (a learned one loads its checkpoint once); every episode
    starts with ``controller.reset(env, seed)``, so nothing carries over between episodes. The
    episode itself runs where libsumo has never simulated (:func:`marl_tsc.isolation.in_fresh_simulator`),
    so its numbers do not depend on which episodes ran in the same worker before it."""
    start = time.perf_counter()
    key = json.dumps([task.controller, task.controller_options], sort_keys=True, default=str)
    if key not in _controllers:
        _controllers[key] = make_controller(task.controller, **task.controller_options)
    metrics, sumo_s = in_fresh_simulator(_fresh_episode, (_controllers[key], task.env_kwargs(), task.seed))
    row = {k: getattr(task, k) for k in KEY}
    timing = {"wall_s": time.perf_counter() - start, "sumo_s": sumo_s}
    return {**row, **{m: metrics[m] for m in METRICS}, **timing}


def _fresh_episode(job: tuple[Controller, dict[str, Any], int]) -> tuple[dict[str, float], float]:
    """One episode of ``TrafficSignalEnv(**env_kwargs)`` under the controller with SUMO seed
    ``seed``: its metrics and its seconds inside SUMO's step. Run through
    :func:`marl_tsc.isolation.in_fresh_simulator` by evaluation and validation alike."""
    controller, env_kwargs, seed = job
    env = TrafficSignalEnv(**env_kwargs)
    try:
        metrics = run_episode(env, controller, seed)
    finally:
        env.close()
    return metrics, env.sumo_seconds


def plan(
    net: str,
    demands: Sequence[str] | None,
    controllers: Sequence[str],
    runs: int,
    seed: int = EVALUATION_SEED,
    env_options: dict | None = None,
    controller_options: dict[str, dict] | None = None,
) -> list[EpisodeTask]:
    """Check every (controller, demand) before anything runs; return the episode tasks.

    Each controller is handed the scenario, its network and the env options, and says which
    options it needs on top (a SUMO program to load, or the options a model was trained with);
    an option the caller gave that a model contradicts is a :class:`ControllerError`."""
    tasks, _ = _checked_plan(net, demands, controllers, runs, seed, env_options, controller_options)
    return tasks


def _checked_plan(
    net: str,
    demands: Sequence[str] | None,
    controllers: Sequence[str],
    runs: int,
    seed: int,
    env_options: dict | None,
    controller_options: dict[str, dict] | None,
) -> tuple[list[EpisodeTask], dict[str, Controller]]:
    """:func:`plan`'s tasks and the controllers it built and checked, by name."""
    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    env_options = dict(env_options or {})
    controller_options = controller_options or {}
    unknown = [
        c for c in controllers if c not in CONTROLLERS and "controller" not in controller_options.get(c, {})
    ]
    if unknown:
        raise ControllerError(f"unknown controller(s) {unknown}; expected some of {list(CONTROLLERS)}")
    built = {name: make_controller(name, **controller_options.get(name, {})) for name in controllers}
    models = {name: getattr(controller, "model_id", "") for name, controller in built.items()}
    tasks = []
    for demand in scenarios.demands_of(net, demands):
        env_args = demand.env_kwargs(net)
        probe = TrafficSignalEnv(**env_args, **env_options)  # the scenario and its network, once
        for name, controller in built.items():
            options = {**env_options, **controller.env_options(probe.scenario, probe.network, env_options)}
            controller.check(TrafficSignalEnv(**env_args, **options))
            own = controller_options.get(name, {})
            tasks += [
                EpisodeTask(
                    name,
                    demand.label,
                    run,
                    seed + run,
                    str(net),
                    demand.pattern,
                    demand.route_files,
                    options,
                    own,
                    models[name],
                )
                for run in range(runs)
            ]
    return tasks, built


def evaluation_run(
    net: str,
    controller: str,
    settings: dict | None = None,
    env_options: dict | None = None,
    seed: int = EVALUATION_SEED,
) -> tuple[TrafficSignalEnv, Controller]:
    """The env (not reset yet) and the controller of one evaluation run of ``controller``
    (options ``settings``) on ``net`` with SUMO seed ``seed``, set up as :func:`plan` sets it up:
    ``env_options``, then what the controller adds (a program to load, a model's own options).
    For scripts that step a run themselves to look inside it; reset both with ``seed``."""
    (task,), built = _checked_plan(
        net, None, [controller], 1, seed, env_options, {controller: settings or {}}
    )
    return TrafficSignalEnv(**task.env_kwargs()), built[controller]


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


class EvaluationRun:
    """An evaluation opened, with its episodes still to run: :func:`evaluate` in three steps, so
    that another caller's pool can run the episodes beside its own tasks (the benchmark runs the
    baselines' tuning beside the trainings: :func:`marl_tsc.pipeline.train_models`).

    Opening it checks every (controller, demand) (:func:`plan`), checks that ``out`` holds no
    evaluation of another configuration (one that adds controllers goes on there:
    :func:`marl_tsc.evaluation_files.merged_config`), and reads the rows an earlier run
    finished: ``todo`` holds the :class:`EpisodeTask` still to run (give each to
    :func:`episode_task` in a worker), :meth:`record` appends one finished episode's row to
    ``episodes.csv`` at once (so an interrupted evaluation keeps it), and :meth:`finish` writes
    the summaries and the report.
    The arguments are :func:`evaluate`'s; ``wall_s`` counts from opening to finishing."""

    def __init__(
        self,
        net: str,
        demands: Sequence[str] | None,
        controllers: Sequence[str],
        runs: int,
        out: Path,
        *,
        seed: int = EVALUATION_SEED,
        reference: str | None = "delay_based",
        env_options: dict | None = None,
        controller_options: dict[str, dict] | None = None,
    ) -> None:
        self.started = time.perf_counter()
        self.out = output_folder(out)
        self.controllers = list(controllers)
        self.reference = reference
        self.controller_options = controller_options or {}
        self.tasks = plan(net, demands, controllers, runs, seed, env_options, controller_options)
        config = {  # models are told apart by their rows' checkpoint hash, not by their paths
            "net": str(net),
            "seed": seed,
            "env_options": env_options or {},
            "controller_options": {
                name: {k: v for k, v in options.items() if k != "checkpoint"}
                for name, options in self.controller_options.items()
            },
        }
        self.episodes = self.out / "episodes.csv"
        models = {t.controller: t.model for t in self.tasks}
        config_path = self.out / "config.json"
        rows = read_rows(self.episodes)
        evaluated = {r["controller"] for r in rows}
        config = merged_config(config_path, config, self.controllers, evaluated)
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(config_path, config)
        self.rows = drop_other_models(self.episodes, rows, models)
        done = {_row_key(r) for r in self.rows}
        self.todo = [t for t in self.tasks if _task_key(t) not in done]
        self.failures: list[Outcome] = []
        self.episode_s = 0.0  # wall seconds of the episodes recorded since opening, summed
        if not self.episodes.exists():
            with self.episodes.open("w", newline="", encoding="utf-8") as handle:
                csv.DictWriter(handle, fieldnames=list(COLUMNS)).writeheader()

    def record(self, outcome: Outcome) -> None:
        """Keep one finished episode of ``todo``: its row is appended to ``episodes.csv`` at
        once; a failed one is kept as a failure (said on stderr), never dropped."""
        if outcome.error is not None:
            self.failures.append(outcome)
            print(f"failed: {asdict(outcome.task)}: {outcome.error}", file=sys.stderr)
            return
        with self.episodes.open("a", newline="", encoding="utf-8") as handle:
            csv.DictWriter(handle, fieldnames=list(COLUMNS)).writerow(outcome.result)
        self.rows.append(outcome.result)
        self.episode_s += float(outcome.result["wall_s"])

    def finish(self) -> Evaluation:
        """Summaries, paired differences, box plots and the report of every row this
        configuration asks for (module docstring)."""
        # in the planned order, not the order the episodes finished in: every mean below is then
        # the same float whether the run went straight through or was resumed after a kill
        order = {_task_key(t): i for i, t in enumerate(self.tasks)}
        rows = sorted((r for r in self.rows if _row_key(r) in order), key=lambda r: order[_row_key(r)])
        controllers, out, reference = self.controllers, self.out, self.reference
        summary = summarize(rows, METRICS, by=("controller", "demand"))
        comparison = paired(rows, METRICS, reference) if reference in controllers else []
        files = {
            "episodes": self.episodes,
            "summary": write_csv(out / "summary.csv", summary),
            "paired": write_csv(out / "paired.csv", comparison) if comparison else None,
        }
        demand_labels = list(dict.fromkeys(r["demand"] for r in rows))
        if rows:
            for metric in PLOT_METRICS:
                files[f"box_{metric}"] = box_plots(
                    rows, metric, controllers, demand_labels, out / f"box_{metric}.png"
                )
        wall = time.perf_counter() - self.started
        forced = [c for c, o in self.controller_options.items() if o.get("force") and c in controllers]
        ran = len(self.todo)
        text = report(
            summary, comparison, controllers, demand_labels, ran, wall, self.episode_s, self.failures, forced
        )
        files["report"] = write_text(out / "report.md", text)
        return Evaluation(
            rows, summary, comparison, self.failures, {k: v for k, v in files.items() if v}, wall, ran
        )


def _task_key(task: EpisodeTask) -> tuple[str, ...]:
    """What tells an episode apart (:data:`KEY`), as its row in ``episodes.csv`` reads it back."""
    return tuple(str(getattr(task, k)) for k in KEY)


def _row_key(row: dict) -> tuple[str, ...]:
    return tuple(str(row[k]) for k in KEY)


def run_evaluation(
    run: EvaluationRun,
    *,
    workers: int | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
) -> Evaluation:
    """Run an opened evaluation's episodes in a pool of its own (:func:`make_executor`) and
    finish it."""
    bar = _progress(len(run.todo), progress)
    if run.todo:
        for outcome in make_executor(backend, workers, address).run(episode_task, run.todo):
            run.record(outcome)
            bar.update(1)
    bar.close()
    return run.finish()


@releasing
def evaluate(
    net: str,
    demands: Sequence[str] | None,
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
    run = EvaluationRun(
        net,
        demands,
        controllers,
        runs,
        out,
        seed=seed,
        reference=reference,
        env_options=env_options,
        controller_options=controller_options,
    )
    return run_evaluation(run, workers=workers, progress=progress, backend=backend, address=address)


def validate(
    q_network: torch.nn.Module,
    obs_scale: float,
    env_kwargs: dict[str, Any],
    runs: int,
    metric: str = "avg_queue",
) -> float:
    """Mean ``metric`` (default ``avg_queue``, veh/lane) of the greedy policy of ``q_network``
    (a learner's ``q``, or a snapshot ensemble; it reads observations times ``obs_scale``) over
    validation runs 0 .. runs-1 (:func:`marl_tsc.seeds.validation_seed`, disjoint from
    evaluation seeds).

    The episode loop of every controller, each run where libsumo has never simulated (as every
    evaluation episode: :func:`marl_tsc.isolation.in_fresh_simulator`), so a score does not
    depend on what the training process simulated before; the controller has its own generator,
    so the training's random draws are unchanged. The :data:`marl_tsc.training.Validate`
    function of model selection."""
    controller = DQNController.from_network(q_network, obs_scale)
    jobs = [(controller, env_kwargs, validation_seed(r)) for r in range(runs)]
    return float(np.mean([in_fresh_simulator(_fresh_episode, job)[0][metric] for job in jobs]))


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="episodes", unit="ep", disable=not enabled or total == 0, file=sys.stderr)
