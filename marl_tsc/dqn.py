"""Double DQN for traffic-signal control, batched over agents (paper section III-C, Table II).

Reads top to bottom like CleanRL's ``dqn.py``: the configuration, the Q-network, the replay
buffer, the exploration schedule, action selection, the learning step, then the training loop.
Unlike a script it is importable: :func:`train` runs a whole training and returns its log.

Batched over agents from the start: one forward pass chooses every junction's action, the replay
buffer holds all agents' transitions, and one set of weights is shared by all agents
(independent learners: each agent treats the others as part of its environment). The paper's
single intersection is the case n_agents = 1.

Choices the paper leaves open (its Fig. 3 is not available):

- Q-network: an MLP, inputs -> 64 -> 64 -> actions, ReLU (``hidden``).
- Exploration: epsilon decays exponentially with the number of decision steps, as in the 2019
  PyTorch DQN tutorial whose constants the paper's Table II matches:
  ``eps = end + (start - end) * exp(-decisions / eps_decay)``, with ``eps_decay`` = 3000
  decisions (about 20 of the paper's 1800 s episodes; eps ~ 0.06 after 100 episodes).
- Learning: one minibatch update per decision step once the buffer holds ``batch_size``
  transitions; no gradient clipping in the paper preset.
- Target network: copied every ``target_update_seconds`` = 1800 simulated seconds (one episode).
- Replay memory: ``buffer_size`` transitions in total (all agents together).
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from marl_tsc.seeds import training_seed, validation_seed


# -- configuration -------------------------------------------------------------------------------
@dataclass
class DQNConfig:
    """Hyper-parameters; the defaults are the paper's Table II where it gives them."""

    hidden: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the Q-network MLP"""
    optimizer: str = "sgd"
    """"sgd" (the paper) or "adam\""""
    learning_rate: float = 0.01
    """optimizer step size (Table II: 0.01)"""
    momentum: float = 0.9
    """SGD momentum (Table II: 0.9); ignored by Adam"""
    buffer_size: int = 10_000
    """replay memory M, in transitions over all agents (Table II: 10000)"""
    batch_size: int = 128
    """minibatch B (Table II: 128)"""
    gamma: float = 0.999
    """discount factor (Table II: 0.999)"""
    eps_start: float = 0.9
    """starting epsilon (Table II: 0.9)"""
    eps_end: float = 0.05
    """ending epsilon (Table II: 0.05)"""
    eps_decay: float = 3000.0
    """decision steps for epsilon to fall by a factor e towards eps_end"""
    target_update_seconds: int = 1800
    """copy the online network to the target every this many simulated seconds (Table II)"""
    double: bool = True
    """double DQN target, equation (8): online argmax, target evaluation"""
    grad_clip: float | None = None
    """clip the gradient norm to this value; None: no clipping (the paper)"""
    reward_scale: float = 1.0
    """rewards are multiplied by this before learning (1: the paper's raw rewards)"""
    obs_scale: float = 1.0
    """observations are multiplied by this before the network (1: raw queue counts)"""
    dueling: bool = False
    """dueling head: Q = V(s) + A(s, a) - mean_a A(s, a) (Wang et al. 2016); False: one linear head"""
    n_step: int = 1
    """n-step returns: learn from r_t + gamma r_{t+1} + ... + gamma^(n-1) r_{t+n-1} and bootstrap
    from s_{t+n} with gamma^n (shorter at the episode's end); 1: the paper's one-step target"""
    torch_threads: int = 1
    """torch CPU threads for the learner (small networks run fastest on one)"""

    def __post_init__(self) -> None:
        if self.optimizer not in ("sgd", "adam"):
            raise ValueError(f"optimizer must be 'sgd' or 'adam', got {self.optimizer!r}")
        if not 0 < self.gamma <= 1 or self.batch_size < 1 or self.buffer_size < self.batch_size:
            raise ValueError(
                f"need 0 < gamma <= 1 and 1 <= batch_size <= buffer_size; got gamma={self.gamma}, "
                f"batch_size={self.batch_size}, buffer_size={self.buffer_size}"
            )
        if self.n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {self.n_step}")
        self.hidden = tuple(int(h) for h in self.hidden)


# -- Q-network -----------------------------------------------------------------------------------
class QNetwork(nn.Module):
    """MLP from an observation (obs_dim,) to one Q-value per action (n_actions,).

    Works on any leading batch shape: (..., obs_dim) -> (..., n_actions). With ``dueling`` the
    last hidden layer feeds a value head V (1) and an advantage head A (n_actions), combined as
    ``V + A - mean(A)`` (Wang et al., 2016).
    """

    def __init__(
        self, obs_dim: int, n_actions: int, hidden: tuple[int, ...] = (64, 64), dueling: bool = False
    ) -> None:
        super().__init__()
        self.obs_dim, self.n_actions, self.dueling = obs_dim, n_actions, dueling
        layers: list[nn.Module] = []
        width = obs_dim
        for size in hidden:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        if dueling:
            self.value = nn.Linear(width, 1)
            self.advantage = nn.Linear(width, n_actions)
        else:
            layers.append(nn.Linear(width, n_actions))
        self.net = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if not self.dueling:
            return self.net(obs)
        features = self.net(obs)
        advantage = self.advantage(features)
        return self.value(features) + advantage - advantage.mean(dim=-1, keepdim=True)


def masked(q: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Q-values with invalid actions (mask 0) set to -inf, so argmax never picks them."""
    return q.masked_fill(mask == 0, -math.inf)


# -- replay buffer -------------------------------------------------------------------------------
class ReplayBuffer:
    """Preallocated ring buffer shaped (slots, n_agents, ...), as in Stable-Baselines3.

    Each slot holds one decision step of every agent; sampling draws (slot, agent) pairs
    uniformly, so each stored transition is equally likely. Capacity in transitions is
    ``slots * n_agents`` with ``slots = max(1, capacity // n_agents)``.
    """

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, n_actions: int) -> None:
        self.slots = max(1, capacity // n_agents)
        self.n_agents = n_agents
        self.obs = np.zeros((self.slots, n_agents, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((self.slots, n_agents, obs_dim), dtype=np.float32)
        self.actions = np.zeros((self.slots, n_agents), dtype=np.int64)
        self.rewards = np.zeros((self.slots, n_agents), dtype=np.float32)
        self.terminated = np.zeros((self.slots, n_agents), dtype=np.float32)
        self.next_mask = np.ones((self.slots, n_agents, n_actions), dtype=np.int8)
        self.steps = np.ones((self.slots, n_agents), dtype=np.float32)
        self.pos = 0
        self.full = False

    def __len__(self) -> int:
        """Stored transitions (all agents)."""
        return (self.slots if self.full else self.pos) * self.n_agents

    def add(self, obs, actions, rewards, next_obs, terminated, next_mask, steps: int = 1) -> None:
        """Store one decision step of every agent; arrays shaped (n_agents, ...). With n-step
        returns, ``rewards`` is the discounted sum over ``steps`` decisions and ``next_obs`` the
        observation ``steps`` decisions later."""
        i = self.pos
        self.obs[i], self.next_obs[i] = obs, next_obs
        self.actions[i], self.rewards[i] = actions, rewards
        self.terminated[i], self.next_mask[i] = terminated, next_mask
        self.steps[i] = steps
        self.pos = (self.pos + 1) % self.slots
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch_size`` transitions drawn uniformly with replacement; arrays (batch, ...)."""
        filled = self.slots if self.full else self.pos
        slot = rng.integers(0, filled, size=batch_size)
        agent = rng.integers(0, self.n_agents, size=batch_size)
        return {
            "obs": self.obs[slot, agent],
            "actions": self.actions[slot, agent],
            "rewards": self.rewards[slot, agent],
            "next_obs": self.next_obs[slot, agent],
            "terminated": self.terminated[slot, agent],
            "next_mask": self.next_mask[slot, agent],
            "steps": self.steps[slot, agent],
        }

    def state_dict(self) -> dict[str, Any]:
        names = ("obs", "next_obs", "actions", "rewards", "terminated", "next_mask", "steps", "pos", "full")
        return {k: copy.deepcopy(getattr(self, k)) for k in names}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            setattr(self, key, value)


# -- exploration ---------------------------------------------------------------------------------
def epsilon(decisions: int, config: DQNConfig) -> float:
    """Exploration rate after ``decisions`` decision steps (exponential decay)."""
    return config.eps_end + (config.eps_start - config.eps_end) * math.exp(-decisions / config.eps_decay)


def select_actions(
    q_network: QNetwork,
    obs: np.ndarray,
    mask: np.ndarray,
    eps: float,
    rng: np.random.Generator,
    obs_scale: float = 1.0,
) -> np.ndarray:
    """Epsilon-greedy actions for all agents in one forward pass.

    Args:
        obs: (n_agents, obs_dim) observations.
        mask: (n_agents, n_actions) valid actions (1) per agent.
        eps: exploration rate; one uniform draw per agent decides explore or exploit, and an
            exploring agent picks uniformly among its valid actions.

    Returns:
        (n_agents,) int64 actions.
    """
    with torch.no_grad():
        q = q_network(torch.as_tensor(obs * obs_scale, dtype=torch.float32))
        greedy = masked(q, torch.as_tensor(mask)).argmax(dim=-1).numpy()
    explore = rng.random(len(obs)) < eps
    actions = greedy.copy()
    for agent in np.flatnonzero(explore):
        actions[agent] = rng.choice(np.flatnonzero(mask[agent]))
    return actions.astype(np.int64)


# -- learning ------------------------------------------------------------------------------------
def td_target(
    q_network: QNetwork, target_network: QNetwork, batch: dict[str, torch.Tensor], gamma: float, double: bool
) -> torch.Tensor:
    """Learning target y of equation (8), shape (batch,).

    ``y = r + gamma * (1 - terminated) * Q_target(s', argmax_a' Q_online(s', a'))`` (double DQN),
    or ``max_a' Q_target(s', a')`` when ``double`` is False. Invalid next actions are masked.
    Truncation at the horizon is not termination, so those transitions bootstrap. With n-step
    returns the batch has ``steps`` (batch,) and the discount is ``gamma ** steps``.
    """
    with torch.no_grad():
        target_q = masked(target_network(batch["next_obs"]), batch["next_mask"])
        if double:
            best = masked(q_network(batch["next_obs"]), batch["next_mask"]).argmax(dim=-1, keepdim=True)
            next_value = target_q.gather(-1, best).squeeze(-1)
        else:
            next_value = target_q.max(dim=-1).values
        discount = gamma ** batch["steps"] if "steps" in batch else gamma
        return batch["rewards"] + discount * (1.0 - batch["terminated"]) * next_value


def huber(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Equation (6): mean of 0.5 (y - x)^2 where |y - x| < 1, else |y - x| - 0.5."""
    return nn.functional.smooth_l1_loss(x, y, beta=1.0)


def learn_step(
    q_network: QNetwork,
    target_network: QNetwork,
    optimizer: torch.optim.Optimizer,
    batch_np: dict[str, np.ndarray],
    config: DQNConfig,
) -> float:
    """One gradient step on a minibatch; returns the loss."""
    batch = {k: torch.as_tensor(v) for k, v in batch_np.items() if k != "steps" or config.n_step > 1}
    batch["obs"] = batch["obs"] * config.obs_scale
    batch["next_obs"] = batch["next_obs"] * config.obs_scale
    batch["rewards"] = batch["rewards"] * config.reward_scale
    y = td_target(q_network, target_network, batch, config.gamma, config.double)
    x = q_network(batch["obs"]).gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)
    loss = huber(x, y)
    optimizer.zero_grad()
    loss.backward()
    if config.grad_clip is not None:
        nn.utils.clip_grad_norm_(q_network.parameters(), config.grad_clip)
    optimizer.step()
    return float(loss.item())


def make_optimizer(q_network: QNetwork, config: DQNConfig) -> torch.optim.Optimizer:
    if config.optimizer == "adam":
        return torch.optim.Adam(q_network.parameters(), lr=config.learning_rate)
    return torch.optim.SGD(q_network.parameters(), lr=config.learning_rate, momentum=config.momentum)


# -- training ------------------------------------------------------------------------------------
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
        actors: 0 runs the simulation in this process; K > 0 runs K envs in actor processes
            (:mod:`marl_tsc.rollouts`) on ``backend`` (``"local"`` or ``"ray"``, joining
            ``address``), stepped in lockstep with one batched forward pass.
        validate_every: every this many episodes (and after the last), run the greedy policy
            on ``validation_runs`` validation seeds (:func:`marl_tsc.seeds.validation_seed`,
            disjoint from evaluation seeds) and keep the model with the lowest mean queue in
            :func:`best_checkpoint`; 0: no validation (the model to use is the last one).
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


COUNTERS = (
    "decisions",
    "updates",
    "sim_seconds",
    "last_target_update",
    "episode",
    "best_validation",
    "best_episode",
)


class Agent:
    """The learner's state: online and target networks, optimizer, replay, counters, RNG."""

    def __init__(self, obs_dim: int, n_actions: int, n_agents: int, config: DQNConfig, seed: int) -> None:
        self.config = config
        self.obs_dim, self.n_actions, self.n_agents = obs_dim, n_actions, n_agents
        torch.manual_seed(seed)
        self.q = QNetwork(obs_dim, n_actions, config.hidden, config.dueling)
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

    def act(self, obs: np.ndarray, mask: np.ndarray, explore: bool = True) -> np.ndarray:
        eps = epsilon(self.decisions, self.config) if explore else 0.0
        return select_actions(self.q, obs, mask, eps, self.rng, self.config.obs_scale)

    def state_dict(self) -> dict[str, Any]:
        return {
            "q": self.q.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "python_rng": random.getstate(),
            "torch_rng": torch.get_rng_state(),
            "counters": {k: getattr(self, k) for k in COUNTERS},
            "log": copy.deepcopy(self.log),
            "config": asdict(self.config),
            "shape": {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "n_agents": self.n_agents},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.q.load_state_dict(state["q"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"])
        self.rng.bit_generator.state = state["rng"]
        random.setstate(state["python_rng"])
        torch.set_rng_state(state["torch_rng"])
        for key, value in state["counters"].items():
            setattr(self, key, value)
        self.log = list(state["log"])


def save_checkpoint(agent: Agent, path: Path, extra: dict | None = None) -> Path:
    """Write weights, optimizer, replay, counters and RNG states to ``path`` (temp + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save({**agent.state_dict(), "extra": extra or {}}, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`; clear error if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:
        raise ValueError(f"{path} is not a marl_tsc checkpoint: {err}") from err
    if not isinstance(state, dict) or "q" not in state or "shape" not in state:
        raise ValueError(f"{path} is not a marl_tsc checkpoint (no Q-network weights)")
    return state


def agent_from_checkpoint(path: Path) -> Agent:
    """An :class:`Agent` with everything restored from ``path``."""
    state = load_checkpoint(path)
    shape = state["shape"]
    config = DQNConfig(**state["config"])
    agent = Agent(shape["obs_dim"], shape["n_actions"], shape["n_agents"], config, seed=0)
    agent.load_state_dict(state)
    return agent


def _batch(agents: list[str], observations: dict, infos: dict) -> tuple[np.ndarray, np.ndarray]:
    obs = np.stack([observations[a] for a in agents]).astype(np.float32)
    mask = np.stack([infos[a]["action_mask"] for a in agents])
    return obs, mask


def train(config: TrainConfig, on_episode: Callable[[dict], None] | None = None) -> Agent:
    """Train (or resume, when ``config.checkpoint`` exists) and return the agent.

    After every episode a log row is appended to ``agent.log`` (episode metrics, return,
    mean loss, epsilon, per-phase action counts, simulated seconds per wall second), passed to
    ``on_episode``, and the checkpoint is written. ``config.actors`` > 0 runs the simulations in
    that many actor processes (:mod:`marl_tsc.rollouts`).
    """
    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.rollouts import make_envs

    # seeding: one experiment seed fixes Python, numpy, torch and (per episode) SUMO
    random.seed(config.seed)
    np.random.seed(config.seed % 2**32)
    torch.set_num_threads(config.dqn.torch_threads)
    routes = list(config.route_files) or None
    env_kwargs = dict(
        net=config.net, demand=config.demand, seed=config.seed, route_files=routes, **config.env_options
    )
    probe = TrafficSignalEnv(**env_kwargs)  # spaces only: no simulation starts here
    agents = probe.possible_agents
    obs_dim = int(probe.observation_space(agents[0]).shape[0])
    n_actions = int(probe.action_space(agents[0]).n)
    agent = Agent(obs_dim, n_actions, len(agents), config.dqn, config.seed)
    if config.checkpoint is not None and Path(config.checkpoint).exists():
        state = load_checkpoint(config.checkpoint)
        shape = {"obs_dim": obs_dim, "n_actions": n_actions, "n_agents": len(agents)}
        if state["shape"] != shape:
            raise ValueError(
                f"checkpoint {config.checkpoint} was trained on another network or observation: "
                f"{state['shape']}, this run has {shape}; it would resume from it: remove it or "
                "choose another output folder"
            )
        agent.load_state_dict(state)

    writer = _tensorboard(config)
    bar = _progress_bar(config, agent.episode)

    def finished(row: dict) -> None:
        row["validation_queue"] = None  # None, not nan: rows must compare equal after a resume
        due = agent.episode % max(1, config.validate_every) == 0 or agent.episode == config.episodes
        if config.validate_every and due:  # every validate_every episodes, and the last model
            row["validation_queue"] = validate(agent, env_kwargs, config.validation_runs)
            if row["validation_queue"] < agent.best_validation:
                agent.best_validation, agent.best_episode = row["validation_queue"], agent.episode
                if config.checkpoint is not None:
                    save_checkpoint(agent, best_checkpoint(config.checkpoint), {"train": _plain(config)})
            if writer is not None:
                writer.add_scalar("validation/avg_queue", row["validation_queue"], row["episode"])
        agent.log.append(row)
        if config.checkpoint is not None:
            save_checkpoint(agent, config.checkpoint, {"train": _plain(config)})
        if writer is not None:
            for key in TENSORBOARD_SCALARS:
                writer.add_scalar(f"train/{key}", row[key], row["episode"])
            writer.flush()
        bar.update(1)
        bar.set_postfix(queue=f"{row['avg_queue']:.2f}", eps=f"{row['epsilon']:.2f}")
        if on_episode is not None:
            on_episode(row)

    envs = make_envs(env_kwargs, config.actors, config.backend, config.address)
    try:
        run_training(envs, agents, agent, config, finished)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        for env in envs:
            env.close()
    return agent


def best_checkpoint(checkpoint: Path) -> Path:
    """Where training with validation keeps its best model: ``model.pt`` -> ``model.best.pt``."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(f"{checkpoint.stem}.best{checkpoint.suffix}")


def model_to_use(checkpoint: Path) -> Path:
    """The model to evaluate: the validation-selected one when training validated, else the
    last one."""
    best = best_checkpoint(checkpoint)
    return best if best.exists() else Path(checkpoint)


def validate(agent: Agent, env_kwargs: dict[str, Any], runs: int) -> float:
    """Mean ``avg_queue`` (veh/lane) of the greedy policy over validation runs 0 .. runs-1.

    The evaluation loop of every controller (:func:`marl_tsc.evaluate.run_episode`), in this
    process (the training env's episode is over when this is called); the controller has its
    own generator, so the training's random draws are unchanged."""
    from marl_tsc.controllers.learned import DQNController
    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.evaluate import run_episode

    controller = DQNController.from_network(agent.q, agent.config.obs_scale)
    env = TrafficSignalEnv(**env_kwargs)
    try:
        scores = [run_episode(env, controller, validation_seed(r))["avg_queue"] for r in range(runs)]
    finally:
        env.close()
    return float(np.mean(scores))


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
    envs: list[Any], agents: list[str], agent: Agent, config: TrainConfig, finished: Callable[[dict], None]
) -> None:
    """Act, store and learn on ``len(envs)`` = K envs in lockstep until ``config.episodes`` have
    finished; ``finished(row)`` gets each episode's log row as it ends.

    Each decision step: one batched forward pass over the K x N agents, the K envs step at once,
    every env's transitions go to the replay buffer, then one learning step and the target
    update check. An env whose episode ends starts the next episode number at once (seed
    :func:`marl_tsc.seeds.training_seed`). With K = 1 this is the classic loop: act, step, store,
    learn. With K > 1 the learner makes one update per K env steps, epsilon decays per decision
    step (not per env step), and a resumed run restarts the episodes that were in flight.
    """
    next_index = agent.episode
    running: dict[int, _Episode] = {}

    def start(k: int) -> None:
        nonlocal next_index
        if next_index >= config.episodes:
            return
        envs[k].reset_async(training_seed(config.seed, next_index))
        observations, infos = envs[k].wait()
        obs, mask = _batch(agents, observations, infos)
        now = next(iter(infos.values()))["time"]  # the scenario's begin (0, or e.g. 25200 s)
        counts = np.zeros(agent.n_actions, dtype=np.int64)
        running[k] = _Episode(next_index, obs, mask, now, time.perf_counter(), counts=counts)
        next_index += 1

    for k in range(len(envs)):
        start(k)
    n = len(agents)
    while running:
        active = sorted(running)
        obs = np.concatenate([running[k].obs for k in active])
        mask = np.concatenate([running[k].mask for k in active])
        actions = agent.act(obs, mask)  # one forward pass for every agent of every env
        agent.decisions += 1
        for i, k in enumerate(active):
            mine = actions[i * n : (i + 1) * n]
            running[k].counts += np.bincount(mine, minlength=agent.n_actions)
            envs[k].step_async({a: int(mine[j]) for j, a in enumerate(agents)})
        ended = []
        for i, k in enumerate(active):
            episode = running[k]
            observations, rewards, terminations, truncations, infos = envs[k].wait()
            next_obs, next_mask = _batch(agents, observations, infos)
            reward = np.array([rewards[a] for a in agents], dtype=np.float32)
            terminated = np.array([terminations[a] for a in agents], dtype=np.float32)
            done = all(truncations[a] or terminations[a] for a in agents)
            store(agent, episode, actions[i * n : (i + 1) * n], reward, next_obs, terminated, next_mask, done)
            episode.episode_return += float(reward.mean())
            episode.obs, episode.mask = next_obs, next_mask
            now = next(iter(infos.values()))["time"]
            agent.sim_seconds += now - episode.time
            episode.time = now
            if done:
                ended.append((k, infos))

        if len(agent.buffer) >= config.dqn.batch_size:
            batch = agent.buffer.sample(config.dqn.batch_size, agent.rng)
            loss = learn_step(agent.q, agent.target, agent.optimizer, batch, config.dqn)
            agent.updates += 1
            for k in active:
                running[k].losses.append(loss)
        if agent.sim_seconds - agent.last_target_update >= config.dqn.target_update_seconds:
            agent.target.load_state_dict(agent.q.state_dict())
            agent.last_target_update = agent.sim_seconds

        for k, infos in ended:
            episode = running.pop(k)
            agent.episode += 1
            finished(_log_row(agent, episode, next(iter(infos.values()))["episode"]))
            start(k)


def store(
    agent: Agent,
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
    n, gamma = agent.config.n_step, agent.config.gamma
    episode.pending.append((episode.obs, actions, reward))
    while episode.pending and (len(episode.pending) == n or done):
        steps = len(episode.pending)
        discounted = sum(gamma**j * r for j, (_, _, r) in enumerate(episode.pending))
        obs, first_actions, _ = episode.pending.pop(0)
        agent.buffer.add(obs, first_actions, discounted, next_obs, terminated, next_mask, steps)


def _log_row(agent: Agent, episode: _Episode, metrics: dict) -> dict[str, float]:
    wall = time.perf_counter() - episode.started
    row = {
        "episode": episode.index,
        **metrics,
        "return": episode.episode_return,
        "loss": float(np.mean(episode.losses)) if episode.losses else math.nan,
        "epsilon": epsilon(agent.decisions, agent.config),
        "decisions": float(agent.decisions),
        "sim_seconds_per_s": metrics["seconds"] / wall,
        "wall_s": wall,
    }
    row |= {f"action_{k}": int(c) for k, c in enumerate(episode.counts)}
    return row


TENSORBOARD_SCALARS = ("avg_queue", "avg_wait", "time_loss", "return", "loss", "epsilon", "sim_seconds_per_s")


def _tensorboard(config: TrainConfig) -> Any:
    if config.tensorboard is None:
        return None
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir=str(config.tensorboard))
    writer.add_text("config", "```\n" + json.dumps(_plain(config), indent=2, default=str) + "\n```")
    return writer


def _progress_bar(config: TrainConfig, done: int) -> Any:
    from tqdm import tqdm

    label = f"train {config.net}/{config.demand}"
    return tqdm(
        total=config.episodes,
        initial=done,
        desc=label,
        unit="ep",
        disable=not config.progress,
        position=config.progress_position,
        leave=True,
    )


def _plain(config: TrainConfig) -> dict[str, Any]:
    data = asdict(config)
    for key in ("checkpoint", "tensorboard"):
        data[key] = str(data[key]) if data[key] else None
    return data
