"""The one train-then-evaluate pipeline of every study (``replicate``, ``run``, ``sweep``,
``benchmark``).

    models = [ModelJob("dqn_P1_s0", training_config(preset, "single", "P1", seed=0, ...))]
    plans = [EvaluationPlan("single", ("P1", "P4"), ("dqn_P1_s0", "max_pressure"), runs=100, out=...)]
    study = run_study(models, plans, env_options=preset.env)

1. :func:`train_models` trains every model in worker processes (local pool or Ray); each resumes
   from its checkpoint, validates on validation seeds when its preset says so, and writes its
   training log. A finished model trains no further. Opened evaluations can run their
   episodes in the same pool, after the trainings (``alongside``: the benchmark's tuning).
2. :func:`evaluate_plans`: every :class:`EvaluationPlan` runs its controllers, baselines and
   trained models by label, on common random numbers (:func:`marl_tsc.evaluation.evaluate`),
   each evaluation's episodes in a pool of its own. A trained model is scored
   with its validation-selected checkpoint; evaluation rows carry the checkpoint's hash, so a
   retrained model is evaluated anew and never with an older model's rows.

:func:`run_study` is the two steps in a row; the benchmark calls them one by one, with the
baselines' tuning beside the trainings and the options it selected in the plans. Tables, plots
and the report are the caller's (:mod:`marl_tsc.paper_report` for the paper).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from marl_tsc.evaluation import EVALUATION_SEED, Evaluation, EvaluationRun, episode_task, evaluate, validate
from marl_tsc.executor import Outcome, default_workers, make_executor
from marl_tsc.files import write_csv
from marl_tsc.learner import load_resumable, model_to_use
from marl_tsc.presets import Preset
from marl_tsc.training import TrainConfig, train

LEARNED = "dqn"  # the controller of every trained model
TRAINING, EPISODE = "training", "episode"  # the two kinds of task in train_models' pool


def training_config(
    preset: Preset,
    net: str,
    demand: str | None,
    seed: int,
    checkpoint: Path,
    *,
    episodes: int | None = None,
    route_files: Sequence[str] = (),
    env_options: dict[str, Any] | None = None,
    **settings: Any,
) -> TrainConfig:
    """The :class:`~marl_tsc.training.TrainConfig` of one model trained with ``preset``:
    its env options (``env_options`` override them), hyper-parameters, episodes (``episodes``
    overrides them) and model selection; ``settings`` are further TrainConfig fields
    (tensorboard, progress, actors, ...)."""
    return TrainConfig(
        net=net,
        demand=demand,
        route_files=tuple(str(r) for r in route_files),
        episodes=preset.episodes if episodes is None else episodes,
        seed=seed,
        env_options={**preset.env, **(env_options or {})},
        dqn=replace(preset.dqn),
        checkpoint=Path(checkpoint),
        validate_every=preset.validate_every,
        validation_runs=preset.validation_runs,
        validation_metric=preset.validation_metric,
        keep_validated=preset.keep_validated,
        ensemble=preset.ensemble,
        **settings,
    )


@dataclass(frozen=True)
class ModelJob:
    """One model to train: its label (the controller name its rows carry), its training, and
    where its training log goes (CSV, one row per episode; default ``<checkpoint>.csv``)."""

    label: str
    config: TrainConfig
    log: Path | None = None


@dataclass
class TrainedModel:
    """A trained model: ``model`` is the checkpoint to evaluate (validation-selected when the
    training validated), ``log`` its training log (one row per episode), ``trained_now`` the
    episodes trained in this call."""

    label: str
    model: Path
    log: list[dict]
    trained_now: int
    wall_s: float


def train_task(job: ModelJob) -> TrainedModel:
    """Worker: train (or resume) one model, with validation when its config asks for it;
    writes its training log."""
    start = time.perf_counter()
    checkpoint = Path(job.config.checkpoint)
    resumed = load_resumable(checkpoint, warn=False)  # train() says which file it resumes from
    before = resumed["counters"]["episode"] if resumed else 0
    learner = train(job.config, validate if job.config.validate_every else None)
    write_csv(job.log or checkpoint.with_suffix(".csv"), learner.log)
    return TrainedModel(
        job.label,
        model_to_use(checkpoint),
        learner.log,
        learner.episode - before,
        time.perf_counter() - start,
    )


@dataclass(frozen=True)
class EvaluationPlan:
    """One evaluation of a study: ``controllers`` (in table order) evaluated on ``net`` /
    ``demands`` for ``runs`` runs into ``out``, paired against ``reference``. A controller is a
    baseline name, or a trained model: ``models`` maps such a controller name to the label of
    its :class:`ModelJob` (default: the name is the label); ``options`` maps a baseline's name to
    its options (e.g. those :func:`marl_tsc.tuning.tune` selected; default: its defaults)."""

    net: str
    demands: tuple[str, ...] | None
    controllers: tuple[str, ...]
    runs: int
    out: Path
    reference: str | None = None
    seed: int = EVALUATION_SEED
    models: dict[str, str] = field(default_factory=dict, hash=False)
    options: dict[str, dict[str, Any]] = field(default_factory=dict, hash=False)
    env_options: dict[str, Any] = field(default_factory=dict, hash=False)
    """This plan's env options over the study's (a protocol's per-map step and yellow)."""


@dataclass
class Study:
    """What :func:`run_study` produced: the trained models by label, one evaluation per plan
    (in order), the failures (label or task, error) and wall times (s)."""

    trained: dict[str, TrainedModel]
    evaluations: list[Evaluation]
    failures: list[dict] = field(default_factory=list)
    wall_s: dict[str, float] = field(default_factory=dict)
    profile: dict[str, float] = field(default_factory=dict)
    """summed over every episode of every process (s): ``training_sumo_s`` / ``training_episode_s``
    (inside SUMO's step / whole episodes, learning included), the same for ``evaluation_``"""


def train_models(
    jobs: Sequence[ModelJob],
    *,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    alongside: Sequence[EvaluationRun] = (),
) -> tuple[dict[str, TrainedModel], list[dict]]:
    """Train every job (in parallel); returns the trained models by label and the failures.

    ``alongside``: opened evaluations whose episodes run in the same pool, handed out after
    every training (the shortest work last: it fills the cores that the last trainings leave
    idle); each finished episode is recorded into its evaluation at once, which the caller then
    finishes (:meth:`~marl_tsc.evaluation.EvaluationRun.finish`). The pool has ``workers``
    processes (default: one per CPU core, as ``--workers`` says; never more than the tasks)."""
    trained: dict[str, TrainedModel] = {}
    failures: list[dict] = []
    episodes = [(i, task) for i, run in enumerate(alongside) for task in run.todo]
    tasks = [(TRAINING, job) for job in jobs] + [(EPISODE, pair) for pair in episodes]
    if not tasks:
        return trained, failures
    executor = make_executor(backend, min(workers or default_workers(), len(tasks)), address)
    started = time.perf_counter()
    finished_before = done = 0
    bar = tqdm(
        total=len(episodes),
        desc="episodes beside the trainings",
        unit="ep",
        disable=not progress or not episodes,
        file=sys.stderr,
        position=len(jobs),
    )
    for outcome in executor.run(_work, tasks):
        kind, item = outcome.task
        if kind == EPISODE:
            index, task = item
            alongside[index].record(Outcome(task, outcome.result, outcome.error, outcome.attempts))
            bar.update(1)
            continue
        done += 1
        if outcome.error is None:
            trained[outcome.result.label] = outcome.result
            finished_before += outcome.result.trained_now == 0
        else:
            failures.append({"task": f"training {item.label}", "error": outcome.error})
            print(f"training {item.label} failed: {outcome.error}", file=sys.stderr)
        if progress and done < len(jobs):
            line = _training_eta(done, len(jobs), time.perf_counter() - started, finished_before)
            tqdm.write(line, file=sys.stderr)
    bar.close()
    return trained, failures


def _work(task: tuple[str, Any]) -> Any:
    """Worker entry point of :func:`train_models`' pool: a training (a :class:`ModelJob`) or an
    evaluation episode (its evaluation's index and :class:`~marl_tsc.evaluation.EpisodeTask`)."""
    kind, item = task
    return train_task(item) if kind == TRAINING else episode_task(item[1])


def _training_eta(done: int, total: int, elapsed: float, finished_before: int = 0) -> str:
    """The progress line after ``done`` of ``total`` trainings: the remaining ones at the mean
    pace so far (models of one study train the same episodes); ``finished_before`` of the
    ``done`` were already trained (a resumed study) and say nothing about the pace."""
    line = f"trained {done}/{total} models in {elapsed / 60:.1f} min"
    if finished_before:
        line += f" ({finished_before} were already trained)"
    if done == finished_before:
        return line
    left = elapsed / (done - finished_before) * (total - done)
    return f"{line}; training ETA {left / 60:.1f} min"


def run_study(
    models: Sequence[ModelJob],
    plans: Sequence[EvaluationPlan],
    *,
    env_options: dict[str, Any] | None = None,
    workers: int | None = None,
    train_workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    train_backend: str | None = None,
    progress: bool = True,
    strict: bool = True,
) -> Study:
    """Train ``models``, then run every evaluation plan with ``env_options``; training runs on
    ``train_backend`` (default: ``backend``) with ``train_workers`` (default: ``workers``).

    ``strict``: a failed training or evaluation episode raises RuntimeError (the replication
    needs every number); otherwise failures are collected in :attr:`Study.failures` and the
    failed models left out of the evaluations."""
    started = time.perf_counter()
    local = train_backend == "local"
    trained, failures = train_models(
        models,
        workers=train_workers or workers,
        backend=train_backend or backend,
        address=None if local else address,
        progress=progress,
    )
    train_wall = time.perf_counter() - started
    study = evaluate_plans(
        models,
        plans,
        trained,
        failures,
        env_options=env_options,
        workers=workers,
        backend=backend,
        address=address,
        progress=progress,
        strict=strict,
    )
    study.wall_s = {"training": train_wall, **study.wall_s, "total": time.perf_counter() - started}
    return study


def evaluate_plans(
    models: Sequence[ModelJob],
    plans: Sequence[EvaluationPlan],
    trained: dict[str, TrainedModel],
    failures: list[dict] | None = None,
    *,
    env_options: dict[str, Any] | None = None,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    strict: bool = True,
) -> Study:
    """Step 2 of :func:`run_study`: run every evaluation plan with ``env_options``, the models
    of ``models`` that trained (``trained``, from :func:`train_models`) scored by their
    validation-selected checkpoints; ``failures``, the trainings' own, are kept in the study
    (``strict``: the first raises RuntimeError before anything is evaluated). ``wall_s`` holds
    ``evaluation`` (s)."""
    failures = list(failures or [])
    if failures and strict:
        raise RuntimeError(f"{failures[0]['task']} failed: {failures[0]['error']}")
    labels = {job.label for job in models}
    evaluations = []
    for plan in plans:
        model_of = {c: plan.models.get(c, c) for c in plan.controllers if plan.models.get(c, c) in labels}
        controllers = [c for c in plan.controllers if c not in model_of or model_of[c] in trained]
        options = {
            c: {"controller": LEARNED, "checkpoint": str(trained[model_of[c]].model)}
            if c in model_of
            else {"controller": c, **plan.options[c]}
            for c in controllers
            if c in model_of or plan.options.get(c)
        }
        evaluation = evaluate(
            plan.net,
            plan.demands,
            controllers,
            plan.runs,
            plan.out,
            workers=workers,
            seed=plan.seed,
            reference=plan.reference,
            env_options={**(env_options or {}), **plan.env_options},
            controller_options=options,
            progress=progress,
            backend=backend,
            address=address,
        )
        if evaluation.failures and strict:
            raise RuntimeError(
                f"{len(evaluation.failures)} evaluation episodes failed; see {plan.out / 'report.md'}"
            )
        failures += [{"task": f"{plan.out}: {f.task}", "error": f.error} for f in evaluation.failures]
        evaluations.append(evaluation)
    wall = {"evaluation": sum(e.wall_s for e in evaluations)}
    return Study(trained, evaluations, failures, wall, _profile(trained, evaluations))


def _profile(trained: dict[str, TrainedModel], evaluations: Sequence[Evaluation]) -> dict[str, float]:
    """Where the episodes' time went (:attr:`Study.profile`); rows without ``sumo_s`` (written
    before it was recorded) are left out of both sums."""

    def sums(rows: list[dict]) -> tuple[float, float]:
        timed = [r for r in rows if not math.isnan(r.get("sumo_s", math.nan))]
        return sum(r["sumo_s"] for r in timed), sum(r["wall_s"] for r in timed)

    training = sums([row for model in trained.values() for row in model.log])
    evaluation = sums([row for e in evaluations for row in e.rows])
    return {
        "training_sumo_s": training[0],
        "training_episode_s": training[1],
        "evaluation_sumo_s": evaluation[0],
        "evaluation_episode_s": evaluation[1],
    }
