"""The training loop: episodes of SUMO, one batched decision for every junction, resumable.

    learner = train(TrainConfig(net="single", demand="P1", episodes=200, seed=0))

:func:`train` builds the env(s) (in this process or in actor processes, :mod:`marl_tsc.rollouts`),
creates or resumes the :class:`~marl_tsc.learner.Learner` from its checkpoint, and runs
:func:`run_training`: act (one forward pass for all junctions), step, store, learn, update the
target. After every episode it logs a row, validates when due (with the ``validate`` function it
is given: the loop knows nothing of how a policy is scored), writes the checkpoint and
TensorBoard scalars.
"""

from __future__ import annotations

import copy
import json
import math
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from marl_tsc.dqn import epsilon, learn_step, learning_rate
from marl_tsc.env import TrafficSignalEnv, stack_masks
from marl_tsc.learner import (
    MODEL_OPTIONS,
    Learner,
    best_checkpoint,
    load_resumable,
    q_network,
    save_checkpoint,
    save_model,
    validated_checkpoint,
)
from marl_tsc.rollouts import make_envs
from marl_tsc.seeds import training_seed
from marl_tsc.training_run import TrainConfig, Validate, check_identity, plain_config, run_identity


def train(
    config: TrainConfig,
    validate: Validate | None = None,
    on_episode: Callable[[dict], None] | None = None,
) -> Learner:
    """Train (or resume, when ``config.checkpoint`` exists) and return the learner.

    After every episode a log row is appended to ``learner.log`` (episode metrics, return,
    mean loss, epsilon, per-phase action counts, and the profile :data:`~marl_tsc.metrics.PROFILE_KEYS`:
    the episode's wall seconds, simulated seconds per wall second, wall seconds inside SUMO's step), passed to
    ``on_episode``, and the checkpoint is written. ``config.validate_every`` > 0 needs
    ``validate``; the validated model with the lowest score is kept in
    :func:`~marl_tsc.learner.best_checkpoint`. ``config.actors`` > 0 runs the simulations in
    that many actor processes (:mod:`marl_tsc.rollouts`).
    """
    if config.validate_every and validate is None:
        raise ValueError("validate_every > 0 needs a validate function (marl_tsc.evaluation.validate)")
    # seeding: one experiment seed fixes Python, numpy, torch and (per episode) SUMO
    random.seed(config.seed)
    np.random.seed(config.seed % 2**32)
    torch.set_num_threads(config.dqn.torch_threads)
    env_kwargs = config.env_kwargs()
    probe = TrafficSignalEnv(**env_kwargs)  # spaces only: no simulation starts here
    agents = probe.possible_agents
    obs_dim = int(probe.observation_space(agents[0]).shape[0])
    n_actions = probe.layout.max_actions  # the shared view: every junction's phases, padded
    learner = Learner(obs_dim, n_actions, len(agents), config.dqn, config.seed)
    identity = run_identity(config, probe)
    state = load_resumable(config.checkpoint) if config.checkpoint is not None else None
    if state is not None:
        if state["shape"] != learner.shape:
            raise ValueError(
                f"checkpoint {config.checkpoint} was trained on another network or observation: "
                f"{state['shape']}, this run has {learner.shape}; it would resume from it: remove it or "
                "choose another output folder"
            )
        check_identity(state.get("extra", {}).get("identity"), identity, config)
        learner.load_state_dict(state)
    extra = {
        "train": plain_config(config),
        "env": {k: getattr(probe.options, k) for k in MODEL_OPTIONS},
        "identity": identity,
    }

    writer = _tensorboard(config)
    bar = _progress_bar(config, learner.episode)

    column, metric = config.validation_column, config.validation_metric
    obs_scale = config.dqn.obs_scale

    def finished(row: dict) -> None:
        row[column] = None  # None, not nan: rows must compare equal after a resume
        due = learner.episode % max(1, config.validate_every) == 0 or learner.episode == config.episodes
        if config.validate_every and due:  # every validate_every episodes, and the last model
            row[column] = validate(learner.q, obs_scale, env_kwargs, config.validation_runs, metric)
            if row[column] < learner.best_validation:
                learner.best_validation, learner.best_episode = row[column], learner.episode
                if config.checkpoint is not None:
                    save_model(learner, best_checkpoint(config.checkpoint), extra)
            if config.keep_validated and config.checkpoint is not None:
                save_model(learner, validated_checkpoint(config.checkpoint, learner.episode), extra)
            if config.ensemble >= 2:
                snapshot = (learner.episode, copy.deepcopy(learner.q.state_dict()))
                learner.snapshots = [*learner.snapshots, snapshot][-config.ensemble :]
                if learner.episode == config.episodes and len(learner.snapshots) == config.ensemble:
                    row[f"{column}_ensemble"] = _validate_ensemble(
                        learner, config, validate, env_kwargs, extra
                    )
            if writer is not None:
                writer.add_scalar(f"validation/{metric}", row[column], row["episode"])
        learner.log.append(row)
        if config.checkpoint is not None:
            save_checkpoint(learner, config.checkpoint, extra, keep_previous=True)
        if writer is not None:
            for key in TENSORBOARD_SCALARS:
                writer.add_scalar(f"train/{key}", row[key], row["episode"])
            writer.flush()
        bar.update(1)
        bar.set_postfix(queue=f"{row['avg_queue']:.2f}", eps=f"{row['epsilon']:.2f}")
        if on_episode is not None:
            on_episode(row)

    envs = make_envs(env_kwargs, config.actors, config.backend, config.address, config.fresh_episodes)
    try:
        run_training(envs, agents, learner, config, finished)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        for env in envs:
            env.close()
    return learner


def _validate_ensemble(
    learner: Learner, config: TrainConfig, validate: Validate, env_kwargs: dict[str, Any], extra: dict
) -> float:
    """Score the snapshot ensemble of ``learner.snapshots`` on the validation seeds; keep it as the
    best model when it beats every single validated model (``config.ensemble``). Its members'
    episodes, its score and whether it was kept go into ``extra["ensemble"]`` of the
    checkpoints written from now on. Returns its score (the log's ``validation_<metric>_ensemble``)."""
    episodes = [episode for episode, _ in learner.snapshots]
    members = [weights for _, weights in learner.snapshots]
    ensemble = q_network({"shape": learner.shape, "config": asdict(learner.config), "ensemble": members})
    score = validate(
        ensemble, config.dqn.obs_scale, env_kwargs, config.validation_runs, config.validation_metric
    )
    extra["ensemble"] = {"episodes": episodes, "validation": score, "kept": score < learner.best_validation}
    if score < learner.best_validation:
        learner.best_validation, learner.best_episode = score, learner.episode
        if config.checkpoint is not None:
            save_model(learner, best_checkpoint(config.checkpoint), extra, ensemble=members)
    return score


def _batch(agents: list[str], observations: dict, infos: dict, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Observations (n_agents, obs_dim) and action masks (n_agents, width), the shared view's."""
    obs = np.stack([observations[a] for a in agents]).astype(np.float32)
    return obs, stack_masks(infos, agents, width)


@dataclass
class _Episode:
    """One env's episode in progress."""

    index: int
    obs: np.ndarray
    mask: np.ndarray
    time: float
    started: float
    episode_return: float = 0.0
    losses: list[float] = field(default_factory=list)
    counts: np.ndarray | None = None
    pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    """n-step returns: (obs, actions, reward) of the decisions not stored yet"""


def run_training(
    envs: list[Any],
    agents: list[str],
    learner: Learner,
    config: TrainConfig,
    finished: Callable[[dict], None],
) -> None:
    """Act, store and learn on ``len(envs)`` = K envs in lockstep until ``config.episodes`` have
    finished; ``finished(row)`` gets each episode's log row as it ends.

    Each decision step: one batched forward pass over the K x N agents, the K envs step at once,
    every env's transitions go to the replay buffer, then one learning step and the target
    update check. An env whose episode ends starts the next episode number at once (seed
    :func:`marl_tsc.seeds.training_seed`). With K = 1 this is the classic loop: act, step, store,
    learn. With K > 1 the learner makes one update per K env steps, epsilon decays per decision
    step (not per env step), and a resumed run restarts the episodes that were in flight.
    ``config.overlap_learning``: the learning step runs after the actions are sent and before
    the envs answer, so with actor processes it overlaps the simulation; its batch is drawn
    before this step's transitions are stored (not bit-identical to the default order).
    """
    next_index = learner.episode
    running: dict[int, _Episode] = {}

    def start(k: int) -> None:
        nonlocal next_index
        if next_index >= config.episodes:
            return
        envs[k].reset_async(training_seed(config.seed, next_index))
        observations, infos = envs[k].wait()
        obs, mask = _batch(agents, observations, infos, learner.n_actions)
        now = next(iter(infos.values()))["time"]  # the scenario's begin (0, or e.g. 25200 s)
        counts = np.zeros(learner.n_actions, dtype=np.int64)
        running[k] = _Episode(next_index, obs, mask, now, time.perf_counter(), counts=counts)
        next_index += 1

    def learn_once(active: list[int]) -> None:
        if len(learner.buffer) >= config.dqn.batch_size:
            batch = learner.buffer.sample(config.dqn.batch_size, learner.rng, config.dqn.independent)
            lr = learning_rate(learner.decisions, config.dqn)
            loss = learn_step(learner.q, learner.target, learner.optimizer, batch, config.dqn, lr)
            learner.updates += 1
            for k in active:
                running[k].losses.append(loss)

    for k in range(len(envs)):
        start(k)
    n = len(agents)
    while running:
        active = sorted(running)
        obs = np.concatenate([running[k].obs for k in active])
        mask = np.concatenate([running[k].mask for k in active])
        actions = learner.act(obs, mask)  # one forward pass for every agent of every env
        learner.decisions += 1
        for i, k in enumerate(active):
            mine = actions[i * n : (i + 1) * n]
            running[k].counts += np.bincount(mine, minlength=learner.n_actions)
            envs[k].step_async({a: int(mine[j]) for j, a in enumerate(agents)})
        if config.overlap_learning:  # learn while the actors simulate (the batch lacks this step)
            learn_once(active)
        ended = []
        for i, k in enumerate(active):
            episode = running[k]
            observations, rewards, terminations, truncations, infos = envs[k].wait()
            next_obs, next_mask = _batch(agents, observations, infos, learner.n_actions)
            reward = np.array([rewards[a] for a in agents], dtype=np.float32)
            terminated = np.array([terminations[a] for a in agents], dtype=np.float32)
            done = all(truncations[a] or terminations[a] for a in agents)
            store(
                learner, episode, actions[i * n : (i + 1) * n], reward, next_obs, terminated, next_mask, done
            )
            episode.episode_return += float(reward.mean())
            episode.obs, episode.mask = next_obs, next_mask
            now = next(iter(infos.values()))["time"]
            learner.sim_seconds += now - episode.time
            episode.time = now
            if done:
                ended.append((k, infos))

        if not config.overlap_learning:
            learn_once(active)
        if learner.sim_seconds - learner.last_target_update >= config.dqn.target_update_seconds:
            learner.target.load_state_dict(learner.q.state_dict())
            learner.last_target_update = learner.sim_seconds

        for k, infos in ended:
            episode = running.pop(k)
            learner.episode += 1
            metrics = next(iter(infos.values()))["metrics"]
            finished(_log_row(learner, episode, metrics, envs[k].sumo_seconds))
            start(k)


def store(
    learner: Learner,
    episode: _Episode,
    actions: np.ndarray,
    reward: np.ndarray,
    next_obs: np.ndarray,
    terminated: np.ndarray,
    next_mask: np.ndarray,
    done: bool,
) -> None:
    """Put one env step of every agent into the replay buffer (arrays (n_agents, ...)).

    The step waits in ``episode.pending`` until n = ``n_step`` rewards are in (at once for the
    one-step return); the oldest pending decision is then stored with ``sum_j gamma^j r_{t+j}``
    and the observation n decisions later. When the episode ends, every pending decision is
    stored with the rewards it has (fewer than n steps), bootstrapping from the last observation
    unless terminated (truncation at the horizon bootstraps)."""
    n, gamma = learner.config.n_step, learner.config.gamma
    episode.pending.append((episode.obs, actions, reward))
    while episode.pending and (len(episode.pending) == n or done):
        steps = len(episode.pending)
        discounted = sum(gamma**j * r for j, (_, _, r) in enumerate(episode.pending))
        obs, first_actions, _ = episode.pending.pop(0)
        learner.buffer.add(obs, first_actions, discounted, next_obs, terminated, next_mask, steps)


def _log_row(learner: Learner, episode: _Episode, metrics: dict, sumo_s: float) -> dict[str, float]:
    wall = time.perf_counter() - episode.started
    row = {
        "episode": episode.index,
        **metrics,
        "return": episode.episode_return,
        "loss": float(np.mean(episode.losses)) if episode.losses else math.nan,
        "epsilon": epsilon(learner.decisions, learner.config),
        "decisions": float(learner.decisions),
        "sim_seconds_per_s": metrics["seconds"] / wall,
        "wall_s": wall,
        "sumo_s": sumo_s,
    }
    row |= {f"action_{k}": int(c) for k, c in enumerate(episode.counts)}
    return row


TENSORBOARD_SCALARS = ("avg_queue", "avg_wait", "time_loss", "return", "loss", "epsilon", "sim_seconds_per_s")


def _tensorboard(config: TrainConfig) -> Any:
    if config.tensorboard is None:
        return None
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir=str(config.tensorboard))
    writer.add_text("config", "```\n" + json.dumps(plain_config(config), indent=2, default=str) + "\n```")
    return writer


def _progress_bar(config: TrainConfig, done: int) -> Any:
    from tqdm import tqdm

    name = Path(config.net).name if str(config.net).endswith((".sumocfg", ".xml")) else config.net
    label = f"train {name}" + (f"/{config.demand}" if config.demand else "") + f" seed {config.seed}"
    return tqdm(
        total=config.episodes,
        initial=done,
        desc=label,
        unit="ep",
        disable=not config.progress,
        position=config.progress_position,
        leave=True,
    )
