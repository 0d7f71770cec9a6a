"""The learner: everything a DQN training owns, and the checkpoint format that saves it.

A :class:`Learner` holds the online and target Q-networks, the optimiser, the replay buffer,
the counters (decisions, updates, simulated seconds, episodes, best validation) and the random
generators. One learner drives every junction of a network (shared weights); "agent" means a
junction everywhere in marl_tsc, never the learner.

Checkpoint format (a ``torch.save`` dict, written atomically with fsync by
:func:`save_checkpoint`):

| key          | what                                                                    |
|--------------|-------------------------------------------------------------------------|
| ``q``, ``target``, ``optimizer`` | state dicts of the networks and the optimiser       |
| ``buffer``   | the replay ring's position (``pos``, ``full``, ``added``, ``slots``),    |
|              | ``replay``: the folder of its segments beside the checkpoint, and       |
|              | ``segments``: those it needs, oldest first (:mod:`marl_tsc.replay_store`);|
|              | older checkpoints hold the arrays inline, and load too                  |
| ``rng``, ``python_rng``, ``torch_rng`` | generator states (a resumed run continues bit for bit) |
| ``counters`` | :data:`COUNTERS`                                                        |
| ``log``      | one row per finished training episode                                   |
| ``config``   | the :class:`~marl_tsc.dqn.DQNConfig` as a dict                          |
| ``shape``    | ``obs_dim``, ``n_actions``, ``n_agents``                                |
| ``snapshots`` | the Q-network state dicts of the last validated models, as            |
|              | ``(episode, state dict)``, when the training builds a snapshot ensemble  |
| ``ensemble`` | only in an ensemble's checkpoint (``save_model(ensemble=...)``):   |
|              | its members' Q-network state dicts; the model is their mean             |
|              | (:func:`q_network`)                                                     |
| ``extra``    | ``train``: the training run (scenario, seed, env options as given);      |
|              | ``env``: the values of :data:`MODEL_OPTIONS` the model was trained with  |

A training writes its whole state to ``model.pt`` after every episode, with the replay memory as
one new segment (the episode's steps) rather than all of it; the models it keeps besides
(``model.best.pt``, ``model.ep0020.pt``) are written by :func:`save_model` with only the
:data:`MODEL_FIELDS`.

A model acts on the observations, actions and decision interval it was trained with, so whoever
loads one builds the env from ``extra["env"]`` (:func:`trained_env_options`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import random
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from marl_tsc.dqn import (
    DQNConfig,
    MeanQNetwork,
    QNetwork,
    ReplayBuffer,
    epsilon,
    make_optimizer,
    select_actions,
)
from marl_tsc.files import atomic_write
from marl_tsc.replay_store import (
    live_segments,
    read_segment,
    remove_unlisted,
    replay_folder_name,
    write_segment,
)

MODEL_OPTIONS = (
    "observation",
    "reward",
    "delta",
    "yellow",
    "phases",
    "timing",
    "upstream",
    "junction_id",
    "min_green",
)
"""Env options a trained model depends on: what it sees, what it was rewarded for, how long its
decisions last (and with which timing) and which phases its actions mean (the padding is in the
checkpoint's shape). A checkpoint written before ``timing``, ``upstream``, ``junction_id`` and
``min_green`` existed was trained with ``"paper"``, 0, False and 0."""

ADDED_OPTIONS = {"timing": "paper", "upstream": 0.0, "junction_id": False, "min_green": 0.0}
"""MODEL_OPTIONS added after checkpoints were first written, with the value every earlier model
was trained with; a model's identity leaves them out at that value, so it does not change."""

COUNTERS = (
    "decisions",
    "updates",
    "sim_seconds",
    "last_target_update",
    "episode",
    "best_validation",
    "best_episode",
)


class Learner:
    """The learner's state: online and target networks, optimiser, replay, counters, RNG.

    Args:
        obs_dim: length of one junction's observation.
        n_actions: actions per junction (the largest junction's; masks pad the rest).
        n_agents: junctions driven by the network (the replay's second axis; with
            ``config.independent`` also the number of per-agent networks).
        config: hyper-parameters.
        seed: seeds torch (initial weights) and the learner's numpy generator (exploration,
            minibatch sampling).
    """

    def __init__(self, obs_dim: int, n_actions: int, n_agents: int, config: DQNConfig, seed: int) -> None:
        self.config = config
        self.obs_dim, self.n_actions, self.n_agents = obs_dim, n_actions, n_agents
        torch.manual_seed(seed)
        per_agent = n_agents if config.independent else None  # independent DQN: one network per agent
        self.q = QNetwork(obs_dim, n_actions, config.hidden, config.dueling, per_agent)
        self.target = copy.deepcopy(self.q)
        self.optimizer = make_optimizer(self.q, config)
        self.buffer = ReplayBuffer(config.buffer_size, n_agents, obs_dim, n_actions)
        self.rng = np.random.default_rng(seed)
        self.decisions = 0
        self.updates = 0
        self.sim_seconds = 0.0
        self.last_target_update = 0.0
        self.episode = 0
        self.best_validation = math.inf  # lowest mean validation queue so far (veh/lane)
        self.best_episode = 0  # episodes trained when that model was saved
        self.log: list[dict] = []
        self.snapshots: list[tuple[int, dict[str, torch.Tensor]]] = []  # (episode, Q state dict)
        # per replay folder: (buffer steps stored when its last checkpoint was written, the
        # segments that checkpoint lists), so that the next one adds only the new steps
        self.replay_saved: dict[Path, tuple[int, list[str]]] = {}

    @property
    def shape(self) -> dict[str, int]:
        return {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "n_agents": self.n_agents}

    def act(self, obs: np.ndarray, mask: np.ndarray, explore: bool = True) -> np.ndarray:
        """Epsilon-greedy actions (n,) for observations (n, obs_dim) and masks (n, n_actions)."""
        eps = epsilon(self.decisions, self.config) if explore else 0.0
        return select_actions(self.q, obs, mask, eps, self.rng, self.config.obs_scale)

    def state_dict(self) -> dict[str, Any]:
        """Everything but the replay memory's arrays: ``buffer`` holds the ring's position
        alone (:func:`save_checkpoint` adds where its segments are)."""
        return {
            "q": self.q.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.position(),
            "rng": self.rng.bit_generator.state,
            "python_rng": random.getstate(),
            "torch_rng": torch.get_rng_state(),
            "counters": {k: getattr(self, k) for k in COUNTERS},
            "log": copy.deepcopy(self.log),
            "snapshots": copy.deepcopy(self.snapshots),
            "config": asdict(self.config),
            "shape": self.shape,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a checkpoint read by :func:`load_checkpoint`, its replay memory from the
        segments it lists (or from its inline arrays, as older checkpoints hold it)."""
        self.q.load_state_dict(state["q"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        buffer = state["buffer"]
        self.buffer.load_state_dict(buffer)
        if "segments" in buffer:
            folder = Path(buffer["folder"])
            for name in buffer["segments"]:
                first, arrays = read_segment(folder, name)
                self.buffer.put_segment(first, arrays)
            self.replay_saved = {folder: (self.buffer.added, list(buffer["segments"]))}
        self.rng.bit_generator.state = state["rng"]
        random.setstate(state["python_rng"])
        torch.set_rng_state(state["torch_rng"])
        for key, value in state["counters"].items():
            setattr(self, key, value)
        self.log = list(state["log"])
        self.snapshots = [(int(episode), q) for episode, q in state.get("snapshots", [])]


def previous_checkpoint(checkpoint: Path) -> Path:
    """Where the checkpoint before the latest is kept: ``model.pt`` -> ``model.prev.pt``."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(f"{checkpoint.stem}.prev{checkpoint.suffix}")


def save_checkpoint(
    learner: Learner, path: Path, extra: dict | None = None, keep_previous: bool = False
) -> Path:
    """Write the learner's whole state to ``path`` (temp file, fsync, rename; a failure leaves
    no temp file), its replay memory as one new segment in the folder
    :func:`~marl_tsc.replay_store.replay_folder_name` beside it: the decision steps stored since
    the learner's last checkpoint there. ``keep_previous``: the checkpoint it replaces becomes
    :func:`previous_checkpoint`, the fallback of :func:`load_resumable`, and keeps its
    segments; segments neither lists are removed once ``path`` is on disk."""
    path = Path(path)
    folder = path.parent / replay_folder_name(path)
    buffer = learner.buffer
    saved, listed = learner.replay_saved.get(folder, (0, []))
    first, end = buffer.steps_since(saved)
    segments = list(listed)
    if end > first:
        name = write_segment(folder, first, end, buffer.segment(first, end))
        segments = [*(n for n in listed if n != name), name]
    segments = live_segments(segments, buffer.added, buffer.slots)
    state = {**learner.state_dict(), "extra": extra or {}}
    state["buffer"] = {**state["buffer"], "replay": folder.name, "segments": segments}

    def write(tmp: Path) -> None:
        torch.save(state, tmp)
        if keep_previous and path.exists():
            os.replace(path, previous_checkpoint(path))

    atomic_write(path, write)
    remove_unlisted(folder, {*segments, *(listed if keep_previous else ())})
    learner.replay_saved[folder] = (buffer.added, segments)
    return path


MODEL_FIELDS = ("q", "config", "shape", "counters", "extra")
"""The checkpoint keys a model needs to act and be identified; the rest is the training's."""


def save_model(
    learner: Learner,
    path: Path,
    extra: dict | None = None,
    ensemble: list[dict[str, torch.Tensor]] | None = None,
) -> Path:
    """Write the learner's model alone to ``path`` (its :data:`MODEL_FIELDS`: kilobytes, not the
    replay memory and optimiser of :func:`save_checkpoint`), atomically. ``ensemble``: the
    Q-network state dicts whose mean is the model (a snapshot ensemble, key ``ensemble``);
    ``q`` stays the learner's own."""
    state = {
        "q": learner.q.state_dict(),
        "config": asdict(learner.config),
        "shape": learner.shape,
        "counters": {k: getattr(learner, k) for k in COUNTERS},
        "extra": extra or {},
    }
    if ensemble is not None:
        state["ensemble"] = list(ensemble)
    return save_state(state, path)


def model_state(state: dict[str, Any], **fields: Any) -> dict[str, Any]:
    """A checkpoint's model alone: its :data:`MODEL_FIELDS` (those it has), without the
    training's state (replay memory, optimiser, generators, log, snapshots); ``fields``
    replace some of them (e.g. ``q=`` a snapshot's weights)."""
    return {**{k: state[k] for k in MODEL_FIELDS if k in state}, **fields}


def save_state(state: dict[str, Any], path: Path) -> Path:
    """Write a checkpoint state as it is (e.g. a :func:`model_state`): temp file, fsync,
    rename, as :func:`save_checkpoint` writes a learner's."""
    return atomic_write(Path(path), lambda tmp: torch.save(state, tmp))


def ensemble_state(states: list[dict[str, Any]]) -> dict[str, Any]:
    """A checkpoint state whose model is the snapshot ensemble of ``states`` (checkpoints of one
    training, e.g. its kept validated models, in order): the last one's model fields (``q``,
    ``config``, ``shape``, ``counters``, ``extra``; no replay memory) with ``ensemble`` their
    Q-networks. ValueError when they differ in shape, network settings or trained env
    options, as models of one training never do."""
    if not states:
        raise ValueError("an ensemble needs at least one checkpoint")
    settings = ("hidden", "dueling", "obs_scale", "independent")

    def kind(state: dict[str, Any]) -> str:
        config = {k: state["config"].get(k) for k in settings}
        return json.dumps([state["shape"], config, trained_env_options(state)], sort_keys=True, default=str)

    if len({kind(state) for state in states}) > 1:
        raise ValueError("ensemble members must share shape, network settings and trained env options")
    return model_state(states[-1], ensemble=[state["q"] for state in states])


def q_network(state: dict[str, Any]) -> QNetwork | MeanQNetwork:
    """The model of a checkpoint, in eval mode: its Q-network, or the mean of its ensemble's
    members (``ensemble`` of :func:`save_checkpoint`). Maps observations (n, obs_dim) to
    Q-values (n, n_actions) as :func:`marl_tsc.dqn.q_rows` reads them."""
    shape, config = state["shape"], state["config"]
    per_agent = shape["n_agents"] if config.get("independent", False) else None

    def network(weights: dict[str, torch.Tensor]) -> QNetwork:
        net = QNetwork(
            shape["obs_dim"],
            shape["n_actions"],
            tuple(config["hidden"]),
            config.get("dueling", False),
            per_agent,
        )
        net.load_state_dict(weights)
        return net

    model = (
        MeanQNetwork([network(w) for w in state["ensemble"]]) if "ensemble" in state else network(state["q"])
    )
    return model.eval()


def model_description(state: dict[str, Any]) -> str:
    """Which model a checkpoint holds, in words for tables: ``"episode 80"`` (the Q-network
    after that training episode) or ``"ensemble of episodes 60 70 80 90"`` (a snapshot
    ensemble; ``"ensemble of 4 models"`` when the checkpoint does not record their episodes)."""
    if "ensemble" not in state:
        return f"episode {state['counters']['episode']}"
    episodes = state.get("extra", {}).get("ensemble", {}).get("episodes")
    if episodes:
        return "ensemble of episodes " + " ".join(str(e) for e in episodes)
    return f"ensemble of {len(state['ensemble'])} models"


def load_resumable(path: Path, warn: bool = True) -> dict[str, Any] | None:
    """The state to resume from: the checkpoint at ``path``, else (missing, or unreadable after a
    crash: empty, truncated) the previous one, said on stderr naming both (``warn``); None when
    there is neither. ValueError naming the folder and how to start over when both are bad."""
    path, previous = Path(path), previous_checkpoint(path)
    try:
        return load_checkpoint(path)
    except (FileNotFoundError, ValueError) as err:
        if not previous.is_file():
            if isinstance(err, FileNotFoundError):
                return None
            raise ValueError(
                f"{err}; there is no previous checkpoint {previous.name} to resume from. To train "
                f"this model anew, remove {path} (or the folder {path.parent})"
            ) from err
        try:
            state = load_checkpoint(previous)
        except ValueError as second:
            raise ValueError(
                f"neither {path.name} nor {previous.name} in {path.parent} is a readable checkpoint "
                f"({err}; {second}). To train this model anew, remove both files (or the folder "
                f"{path.parent})"
            ) from second
        if warn:
            print(
                f"warning: {err}; resuming from the previous checkpoint {previous} "
                f"({state['counters']['episode']} episodes)",
                file=sys.stderr,
            )
        return state


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`; clear error if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except OSError as err:  # the file system's: permission, I/O
        raise OSError(err.errno, f"cannot read checkpoint {path}: {err.strerror or err}") from err
    except Exception as err:
        why = "empty" if path.stat().st_size == 0 else "truncated, or not written by marl_tsc"
        raise ValueError(f"{path} is not a marl_tsc checkpoint ({why}: {type(err).__name__})") from err
    if not isinstance(state, dict) or "q" not in state or "shape" not in state:
        raise ValueError(f"{path} is not a marl_tsc checkpoint (no Q-network weights)")
    buffer = state.get("buffer")
    if isinstance(buffer, dict) and "segments" in buffer:  # where its replay memory is, from here
        folder = path.parent / buffer["replay"]
        missing = [name for name in buffer["segments"] if not (folder / name).is_file()]
        if missing:
            raise ValueError(f"{path} needs replay segments that are not in {folder}: {', '.join(missing)}")
        buffer["folder"] = str(folder)
    return state


def learner_from_checkpoint(path: Path) -> Learner:
    """A :class:`Learner` with everything restored from ``path``."""
    state = load_checkpoint(path)
    shape = state["shape"]
    learner = Learner(
        shape["obs_dim"], shape["n_actions"], shape["n_agents"], DQNConfig(**state["config"]), 0
    )
    learner.load_state_dict(state)
    return learner


def trained_run(state: dict[str, Any]) -> dict[str, Any]:
    """The training run a checkpoint records (net, demand, route_files, seed, env_options, ...);
    empty for a checkpoint written without one."""
    return dict(state.get("extra", {}).get("train", {}))


def trained_env_options(state: dict[str, Any]) -> dict[str, Any]:
    """The :data:`MODEL_OPTIONS` a checkpoint's model was trained with. A checkpoint written
    before they were recorded gives those of its training run's options that it names."""
    recorded = state.get("extra", {}).get("env")
    if recorded is not None:
        return {**ADDED_OPTIONS, **recorded}
    given = trained_run(state).get("env_options", {})
    return {k: v for k, v in given.items() if k in MODEL_OPTIONS}


def model_identity(state: dict[str, Any]) -> str:
    """The identity of a checkpoint's model: SHA-256 (16 hex digits) of its Q-network weights
    (an ensemble's: its members', in order), network settings and trained env options. Two
    checkpoints of one model hash alike wherever they were written (evaluation rows are keyed
    by it)."""
    hasher = hashlib.sha256()
    for weights in state.get("ensemble", [state["q"]]):  # an ensemble: its members, in order
        for key in sorted(weights):
            hasher.update(key.encode())
            hasher.update(weights[key].numpy().tobytes())
    config = {k: state["config"].get(k) for k in ("hidden", "dueling", "obs_scale")}
    options = {k: v for k, v in trained_env_options(state).items() if ADDED_OPTIONS.get(k, ...) != v}
    identity = [config, state["shape"], options]
    hasher.update(json.dumps(identity, sort_keys=True, default=str).encode())
    return hasher.hexdigest()[:16]


def best_checkpoint(checkpoint: Path) -> Path:
    """Where training with validation keeps its best model: ``model.pt`` -> ``model.best.pt``."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(f"{checkpoint.stem}.best{checkpoint.suffix}")


def validated_checkpoint(checkpoint: Path, episode: int) -> Path:
    """Where training keeps the model validated after ``episode`` episodes when it keeps every
    validated model (``keep_validated``): ``model.pt`` -> ``model.ep0020.pt``."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(f"{checkpoint.stem}.ep{episode:04d}{checkpoint.suffix}")


def model_to_use(checkpoint: Path) -> Path:
    """The model to evaluate: the validation-selected one when training validated, else the
    last one."""
    best = best_checkpoint(checkpoint)
    return best if best.exists() else Path(checkpoint)
