"""Double DQN for traffic-signal control, batched over agents (paper section III-C, Table II).

The algorithm alone, readable top to bottom like CleanRL's ``dqn.py``: the configuration, the
Q-network, the replay buffer, the exploration schedule, action selection and the learning step.
The learner that owns these pieces and its checkpoint format are in :mod:`marl_tsc.learner`;
the training loop (episodes, resume, logging, validation) in :mod:`marl_tsc.training`.

Batched over agents from the start: one forward pass chooses every junction's action, the replay
buffer holds all agents' transitions, and one set of weights is shared by all agents
(independent learners: each agent treats the others as part of its environment). The paper's
single intersection is the case n_agents = 1. With ``independent`` every agent has its own
weights instead (independent DQN), still one batched forward pass: the per-agent layers hold
their weights stacked, shape (n_agents, in, out), and each agent learns from its own transitions.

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
- Learning rate: constant (the paper), or with ``lr_end`` a linear decay over decision steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn


# -- configuration -------------------------------------------------------------------------------
@dataclass
class DQNConfig:
    """Hyper-parameters; the defaults are the paper's Table II where it gives them."""

    hidden: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the Q-network MLP"""
    optimizer: str = "sgd"
    """"sgd" (the paper) or "adam\""""
    learning_rate: float = 0.01
    """optimizer step size (Table II: 0.01); the starting one when ``lr_end`` is set"""
    lr_end: float | None = None
    """learning rate at the end of a linear decay from ``learning_rate``; None: constant (the paper)"""
    lr_decay_decisions: int = 36_000
    """decision steps over which the learning rate falls linearly to ``lr_end``, then stays there
    (36000: RESCO's 100 one-hour episodes of 10-s steps); ignored when ``lr_end`` is None"""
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
    independent: bool = False
    """one Q-network per agent (independent DQN), each trained on its own agent's transitions
    (``batch_size`` per agent per update); False: one network shared by every agent"""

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
        if self.lr_end is not None and not (self.lr_end > 0 and self.lr_decay_decisions >= 1):
            raise ValueError(
                f"need lr_end > 0 and lr_decay_decisions >= 1; got lr_end={self.lr_end}, "
                f"lr_decay_decisions={self.lr_decay_decisions}"
            )
        self.hidden = tuple(int(h) for h in self.hidden)


# -- Q-network -----------------------------------------------------------------------------------
class AgentLinear(nn.Module):
    """``n_agents`` linear layers applied side by side: (..., n_agents, in) -> (..., n_agents, out).

    Agent a's layer is ``x @ weight[a] + bias[a]``; weights (n_agents, in, out), bias
    (n_agents, out), initialised as :class:`torch.nn.Linear` initialises one layer
    (uniform in +-1/sqrt(in)).
    """

    def __init__(self, n_agents: int, in_features: int, out_features: int) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)
        self.weight = nn.Parameter(torch.empty(n_agents, in_features, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n_agents, out_features).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.einsum("...ai,aio->...ao", x, self.weight) + self.bias


class QNetwork(nn.Module):
    """MLP from an observation (obs_dim,) to one Q-value per action (n_actions,).

    Shared (``n_agents`` None): one MLP for every agent, on any leading batch shape:
    (..., obs_dim) -> (..., n_actions). Per agent (``n_agents`` an int, independent DQN): one
    MLP per agent, batched; the second-to-last axis runs over the agents in the env's order:
    (..., n_agents, obs_dim) -> (..., n_agents, n_actions) (:func:`q_rows` takes rows instead).
    With ``dueling`` the last hidden layer feeds a value head V (1) and an advantage head A
    (n_actions), combined as ``V + A - mean(A)`` (Wang et al., 2016).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: tuple[int, ...] = (64, 64),
        dueling: bool = False,
        n_agents: int | None = None,
    ) -> None:
        super().__init__()
        self.obs_dim, self.n_actions, self.dueling, self.n_agents = obs_dim, n_actions, dueling, n_agents

        def linear(width: int, size: int) -> nn.Module:
            return nn.Linear(width, size) if n_agents is None else AgentLinear(n_agents, width, size)

        layers: list[nn.Module] = []
        width = obs_dim
        for size in hidden:
            layers += [linear(width, size), nn.ReLU()]
            width = size
        if dueling:
            self.value = linear(width, 1)
            self.advantage = linear(width, n_actions)
        else:
            layers.append(linear(width, n_actions))
        self.net = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if not self.dueling:
            return self.net(obs)
        features = self.net(obs)
        advantage = self.advantage(features)
        return self.value(features) + advantage - advantage.mean(dim=-1, keepdim=True)


class MeanQNetwork(nn.Module):
    """A snapshot ensemble: the mean of its members' Q-values, (..., n_actions) as each member's.

    The members are :class:`QNetwork` s of one shape (one training's validated models), so the
    ensemble reads the same observations and masks as one of them; acting greedily on the mean
    smooths the checkpoint-to-checkpoint swings of one training (Huang et al. 2017, "Snapshot
    Ensembles").
    """

    def __init__(self, members: list[QNetwork]) -> None:
        super().__init__()
        if not members:
            raise ValueError("a snapshot ensemble needs at least one member")
        shapes = {(m.obs_dim, m.n_actions, m.n_agents) for m in members}
        if len(shapes) > 1:
            raise ValueError(f"ensemble members differ in (obs_dim, n_actions, n_agents): {sorted(shapes)}")
        self.members = nn.ModuleList(members)
        self.obs_dim, self.n_actions, self.n_agents = (
            members[0].obs_dim,
            members[0].n_actions,
            members[0].n_agents,
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.stack([member(obs) for member in self.members]).mean(dim=0)


def q_rows(q_network: nn.Module, obs: torch.Tensor) -> torch.Tensor:
    """Q-values (n, n_actions) of observation rows (n, obs_dim). A per-agent network reads the
    rows as agents in the env's order, repeated (n a multiple of its n_agents: several envs'
    decisions stacked)."""
    n_agents = getattr(q_network, "n_agents", None)
    if n_agents is None:
        return q_network(obs)
    if len(obs) % n_agents:
        raise ValueError(f"a per-agent Q-network of {n_agents} agents got {len(obs)} observation rows")
    return q_network(obs.reshape(-1, n_agents, obs.shape[-1])).reshape(len(obs), -1)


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
        self.added = 0  # decision steps stored since the start; step i lives in slot i % slots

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
        self.added += 1

    def sample(
        self, batch_size: int, rng: np.random.Generator, per_agent: bool = False
    ) -> dict[str, np.ndarray]:
        """``batch_size`` transitions drawn uniformly with replacement; arrays (batch, ...).
        ``per_agent`` (independent DQN): ``batch_size`` slots with every agent's transition in
        each, arrays (batch, n_agents, ...), so that each agent's network learns from its own."""
        filled = self.slots if self.full else self.pos
        slot = rng.integers(0, filled, size=batch_size)
        if per_agent:
            names = ("obs", "actions", "rewards", "next_obs", "terminated", "next_mask", "steps")
            return {name: getattr(self, name)[slot] for name in names}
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

    ARRAYS = ("obs", "next_obs", "actions", "rewards", "terminated", "next_mask", "steps")

    def state_dict(self) -> dict[str, Any]:
        """A snapshot of the whole memory: copies of the arrays as CPU tensors (``torch.save``
        writes a tensor's bytes as they are but pickles a numpy array, 3x slower), and the
        :meth:`position`. Training checkpoints write :meth:`segment` s instead
        (:mod:`marl_tsc.replay_store`)."""
        arrays = {k: torch.from_numpy(getattr(self, k).copy()) for k in self.ARRAYS}
        return {**arrays, **self.position()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s snapshot; numpy arrays (checkpoints written before the
        tensors) load as well, and a snapshot without ``added`` counts the fewest steps that fill it so."""
        for key, value in state.items():
            if key in self.ARRAYS or key in ("pos", "full", "added"):
                setattr(self, key, value.numpy() if isinstance(value, torch.Tensor) else value)
        if "added" not in state:  # the fewest steps that leave the ring as it is
            self.added = self.pos + (self.slots if self.full else 0)

    def position(self) -> dict[str, Any]:
        """Where the ring stands, without its arrays: ``pos``, ``full``, ``added``, ``slots``."""
        return {"pos": self.pos, "full": self.full, "added": self.added, "slots": self.slots}

    def steps_since(self, added: int) -> tuple[int, int]:
        """The decision steps ``[first, end)`` stored since the buffer held ``added`` of them and
        still in it: at most ``slots``, the oldest overwritten ones left out."""
        return max(added, self.added - self.slots), self.added

    def segment(self, first: int, end: int) -> dict[str, torch.Tensor]:
        """Copies of decision steps ``[first, end)`` (slots ``i % slots``, oldest first) as CPU
        tensors shaped (end - first, n_agents, ...); keys :attr:`ARRAYS`."""
        if not self.added - self.slots <= first <= end <= self.added:
            raise ValueError(f"steps [{first}, {end}) are not all in the buffer (it holds "
                             f"[{max(0, self.added - self.slots)}, {self.added}))")  # fmt: skip
        index = np.arange(first, end) % self.slots
        return {k: torch.from_numpy(getattr(self, k)[index]) for k in self.ARRAYS}

    def put_segment(self, first: int, arrays: dict[str, Any]) -> None:
        """Write decision steps ``first, first + 1, ...`` back into their slots (a
        :meth:`segment`, from a checkpoint's replay folder); ``pos``, ``full`` and ``added`` are
        the caller's (:meth:`load_state_dict` of a :meth:`position`)."""
        count = len(arrays["actions"])
        index = np.arange(first, first + count) % self.slots
        for k in self.ARRAYS:
            value = arrays[k]
            getattr(self, k)[index] = value.numpy() if isinstance(value, torch.Tensor) else value


# -- exploration and learning-rate schedules ----------------------------------------------------
def epsilon(decisions: int, config: DQNConfig) -> float:
    """Exploration rate after ``decisions`` decision steps (exponential decay)."""
    return config.eps_end + (config.eps_start - config.eps_end) * math.exp(-decisions / config.eps_decay)


def learning_rate(decisions: int, config: DQNConfig) -> float:
    """Optimizer step size after ``decisions`` decision steps: ``learning_rate``, or with
    ``lr_end`` a linear fall to it over ``lr_decay_decisions`` decisions, constant after."""
    if config.lr_end is None:
        return config.learning_rate
    done = min(decisions / config.lr_decay_decisions, 1.0)
    return config.learning_rate + (config.lr_end - config.learning_rate) * done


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
        obs: (n_agents, obs_dim) observations (a per-agent network: in the env's agent order).
        mask: (n_agents, n_actions) valid actions (1) per agent.
        eps: exploration rate; one uniform draw per agent decides explore or exploit, and an
            exploring agent picks uniformly among its valid actions.

    Returns:
        (n_agents,) int64 actions.
    """
    with torch.no_grad():
        q = q_rows(q_network, torch.as_tensor(obs * obs_scale, dtype=torch.float32))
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
    """Learning target y of equation (8), shape (batch,) (per-agent batches: (batch, n_agents)).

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
    lr: float | None = None,
) -> float:
    """One gradient step on a minibatch; returns the loss. ``lr``: this step's step size
    (:func:`learning_rate`); None: the optimizer's own."""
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
    if lr is not None:
        for group in optimizer.param_groups:
            group["lr"] = lr
    optimizer.step()
    return float(loss.item())


def make_optimizer(q_network: QNetwork, config: DQNConfig) -> torch.optim.Optimizer:
    """The paper's SGD with momentum, or Adam, over the online network's parameters; both update
    all parameter tensors in one batched call (``foreach``: the same numbers, fewer ops)."""
    parameters = q_network.parameters()
    if config.optimizer == "adam":
        return torch.optim.Adam(parameters, lr=config.learning_rate, foreach=True)
    return torch.optim.SGD(parameters, lr=config.learning_rate, momentum=config.momentum, foreach=True)
