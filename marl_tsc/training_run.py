"""A training run: its configuration, the identity a resume must match, and its record.

:class:`TrainConfig` says what one training does (scenario, episodes, seed, env options,
hyper-parameters, checkpoint, validation); :func:`run_identity` is what makes two runs the same
run, and :func:`check_identity` refuses to resume a checkpoint of another one;
:func:`plain_config` is the config as a checkpoint records it. The loop is
:func:`marl_tsc.training.train`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from marl_tsc.dqn import DQNConfig
from marl_tsc.env import OPTION_DEFAULTS, OPTION_NAMES, TrafficSignalEnv
from marl_tsc.files import file_digest

Validate = Callable[[torch.nn.Module, float, dict[str, Any], int, str], float]
"""``validate(q_network, obs_scale, env_kwargs, runs, metric)``: a score of the greedy policy of
a Q-network (lower is better), e.g. :func:`marl_tsc.evaluation.validate`: the mean metric over
validation seeds."""


@dataclass
class TrainConfig:
    """One training run.

    Attributes:
        net, demand, route_files: the scenario (see :class:`marl_tsc.env.TrafficSignalEnv`).
        episodes: training episodes (paper: 200 of 1800 s).
        seed: experiment seed: seeds Python, numpy and torch, and derives every SUMO seed
            (:func:`marl_tsc.seeds.training_seed`).
        env_options: options of :class:`marl_tsc.env.TrafficSignalEnv` (delta, horizon, ...).
        dqn: the learner's hyper-parameters.
        checkpoint: file written (atomically) after every episode; training resumes from it.
        tensorboard: folder for TensorBoard scalars (queue, wait, return, loss, epsilon, SUMO
            seconds per wall second) and the resolved config; None: none written.
        progress: show a progress bar of episodes (``progress_position`` stacks several).
        actors: 0 runs one env (see ``fresh_episodes`` for where); K > 0 runs K envs in actor processes
            (:mod:`marl_tsc.rollouts`) on ``backend`` (``"local"`` or ``"ray"``, joining
            ``address``), stepped in lockstep with one batched forward pass.
        fresh_episodes: every episode simulates in a process that never simulated before
            (a new actor process per episode, :mod:`marl_tsc.rollouts`), so one seed gives one
            training wherever it runs: libsumo does not always repeat a simulation in a process
            that has simulated (on cologne1, two trainings with one seed parted from their
            second episode). False: the simulation runs in this process (``actors=0``) or in
            long-lived actors, a little faster. Ray actors (``backend="ray"``) are long-lived
            either way.
        validate_every: every this many episodes (and after the last), run the greedy policy
            on ``validation_runs`` validation seeds (:func:`marl_tsc.seeds.validation_seed`,
            disjoint from evaluation seeds) and keep the model with the lowest mean
            ``validation_metric`` in :func:`~marl_tsc.learner.best_checkpoint`; 0: no
            validation (the model to use is the last one).
        overlap_learning: learn while the envs simulate (:func:`run_training`); pays off with
            ``actors`` >= 1 (the simulation then runs in other processes); changes the order of
            sampling and storing, so results differ from the default.
        validation_metric: the metric of :mod:`marl_tsc.metrics` model selection minimises:
            ``"avg_queue"`` (veh/lane; the paper studies; log column ``validation_queue``) or,
            e.g., ``"delay"`` (s/veh; the RESCO protocol; log column ``validation_delay``).
        keep_validated: also keep every validated model, in
            :func:`~marl_tsc.learner.validated_checkpoint` (``model.ep0020.pt``, ...), for
            studies of model selection; it changes nothing in the training.
        ensemble: K >= 2: after the last validation, the snapshot ensemble of the last K
            validated models (the mean of their Q-values, :class:`~marl_tsc.dqn.MeanQNetwork`)
            is validated on the same seeds as one more candidate (log column
            ``validation_<metric>_ensemble`` of the last episode), and kept in
            :func:`~marl_tsc.learner.best_checkpoint` when it scores lower than every single
            model; the training itself is unchanged. 0: single models only.
    """

    net: str = "single"
    demand: str | None = "P1"
    route_files: tuple[str, ...] = ()
    episodes: int = 200
    seed: int = 0
    env_options: dict = field(default_factory=dict)
    dqn: DQNConfig = field(default_factory=DQNConfig)
    checkpoint: Path | None = None
    tensorboard: Path | None = None
    progress: bool = False
    progress_position: int = 0
    actors: int = 0
    backend: str = "local"
    address: str | None = None
    validate_every: int = 0
    validation_runs: int = 5
    validation_metric: str = "avg_queue"
    keep_validated: bool = False
    ensemble: int = 0
    overlap_learning: bool = False
    fresh_episodes: bool = True

    @property
    def validation_column(self) -> str:
        """The training log's column of validation scores."""
        metric = self.validation_metric
        return "validation_queue" if metric == "avg_queue" else f"validation_{metric}"

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the training env (:class:`~marl_tsc.env.TrafficSignalEnv`)."""
        routes = list(self.route_files) or None
        return dict(net=self.net, demand=self.demand, seed=self.seed, route_files=routes, **self.env_options)


def run_identity(config: TrainConfig, env: TrafficSignalEnv) -> dict[str, Any]:
    """What makes a training run the same run: the scenario's files (by content), demand,
    window and episode length, every env option, the seed and the hyper-parameters. A resumed
    run must match it field by field (:func:`check_identity`)."""
    scenario = env.scenario
    options = {name: getattr(env.options, name) for name in OPTION_NAMES if name != "backend"}  # same traffic
    return {
        "net": str(config.net),
        "network": file_digest(scenario.net_file),
        "routes": [file_digest(r) for r in scenario.route_files],
        "demand": config.demand,
        "begin": scenario.begin,
        "episode_seconds": env.horizon,
        "seed": config.seed,
        "env": json.loads(json.dumps(options, default=str)),
        "dqn": {k: v for k, v in json.loads(json.dumps(asdict(config.dqn))).items() if k != "torch_threads"},
        "overlap_learning": config.overlap_learning,
        "validation_metric": config.validation_metric,  # which model best.pt holds
        "ensemble": config.ensemble,  # and whether it may be an ensemble
    }


ADDED_DEFAULTS = {"env": OPTION_DEFAULTS, "dqn": json.loads(json.dumps(asdict(DQNConfig())))}
"""The default of every env option and DQN hyper-parameter, which an identity recorded before
the setting existed is compared with."""


def check_identity(trained: dict[str, Any] | None, now: dict[str, Any], config: TrainConfig) -> None:
    """ValueError naming every field in which this run differs from the one the checkpoint
    holds (a checkpoint written before identities were recorded is not checked)."""
    if not trained:
        return
    differ = []
    for key, value in now.items():
        if key == "net" or key not in trained:
            continue
        if isinstance(value, dict):
            # an env option or hyper-parameter added since the checkpoint was written had its
            # default value then (each is added with the default that keeps earlier behaviour)
            was = {**ADDED_DEFAULTS.get(key, {}), **trained[key]}
            differ += [f"{key}.{k}: {was.get(k)!r} -> {v!r}" for k, v in value.items() if was.get(k) != v]
        elif trained[key] != value:
            shown = {
                "network": f"{trained['net']} -> {now['net']}, files of other content",
                "routes": "route files of other content",
            }.get(key, f"{trained[key]!r} -> {value!r}")
            differ.append(f"{key}: {shown}")
    if differ:
        raise ValueError(
            f"checkpoint {config.checkpoint} holds a model of another run ({'; '.join(differ)}); "
            "resuming would mix the two: choose another --out, or remove the checkpoint to train anew"
        )


def plain_config(config: TrainConfig) -> dict[str, Any]:
    """The config as plain data, every path absolute: a checkpoint read from another working
    directory (watch, evaluate) finds its scenario files."""
    data = asdict(config)
    for key in ("checkpoint", "tensorboard"):
        data[key] = str(Path(data[key]).resolve()) if data[key] else None
    data["route_files"] = [str(Path(r).resolve()) for r in config.route_files]
    if str(config.net).endswith((".xml", ".sumocfg")):
        data["net"] = str(Path(config.net).resolve())
    return data
