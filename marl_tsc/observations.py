"""Observation functions: :class:`~marl_tsc.state.TrafficState` -> one array per agent.

Each observation is a class with a ``space`` (per agent) and ``__call__`` returning all agents'
observations at once, shape (n_agents, dim). They are looked up by name in :data:`OBSERVATIONS`;
register a new one with :func:`register_observation`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from marl_tsc.state import AgentLayout, TrafficState

OBSERVATIONS: dict[str, type[Observation]] = {}


def register_observation(name: str) -> Callable[[type[Observation]], type[Observation]]:
    """Class decorator: make an observation available as ``observation=name``."""

    def add(cls: type[Observation]) -> type[Observation]:
        OBSERVATIONS[name] = cls
        cls.name = name
        return cls

    return add


class Observation:
    """Base class: subclasses set ``space`` in ``__init__`` and implement ``__call__``;
    ``reads`` names the optional parts of the state they use (``"waiting"``)."""

    name = ""
    reads: tuple[str, ...] = ()

    def __init__(self, layout: AgentLayout) -> None:
        self.layout = layout

    def space(self) -> spaces.Box:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, state: TrafficState) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@register_observation("queue")
class QueueObservation(Observation):
    """Queue length on each incoming lane: the paper's state (section III-B).

    ## Description
    The number of halting vehicles (speed <= 0.1 m/s) on each incoming lane of the agent's
    junction at the decision step, ``S = [q_1, ..., q_n]``. For the paper intersection n = 12.

    ## Observation Space
    ``Box(0, inf, shape=(max_lanes,), float32)``, one entry per incoming lane in the order of
    :mod:`marl_tsc.topology` (approaches clockwise from north, lanes from the rightmost):

    | index | paper intersection lane | unit     |
    |-------|-------------------------|----------|
    | 0-2   | N-C_0, N-C_1, N-C_2     | vehicles |
    | 3-5   | E-C_0, E-C_1, E-C_2     | vehicles |
    | 6-8   | S-C_0, S-C_1, S-C_2     | vehicles |
    | 9-11  | W-C_0, W-C_1, W-C_2     | vehicles |

    Lane 0 carries through and right-turning traffic, lane 1 through, lane 2 left turns. A
    150 m lane holds at most 20 standing vehicles of the paper's type (5 m + 2.5 m gap); the
    space is unbounded above because other vehicle types pack tighter. Junctions with fewer
    lanes than the largest are zero-padded at the end.
    """

    def space(self) -> spaces.Box:
        return spaces.Box(0.0, np.inf, shape=(self.layout.max_lanes,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        return state.halting.astype(np.float32, copy=True)


@register_observation("queue_id")
class QueueAndIdObservation(Observation):
    """Queue lengths plus a one-hot agent id, for a shared network that may treat junctions apart.

    ## Description
    The ``queue`` observation followed by a one-hot vector of the agent's index in
    ``env.possible_agents``.

    ## Observation Space
    ``Box(0, inf, shape=(max_lanes + n_agents,), float32)``: entries ``0 .. max_lanes-1`` as in
    ``queue`` (vehicles), then ``n_agents`` entries, 1 at the agent's own index, else 0.
    """

    def space(self) -> spaces.Box:
        width = self.layout.max_lanes + len(self.layout.agents)
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        return np.concatenate([state.halting.astype(np.float32), junction_ids(self.layout)], axis=1)


@register_observation("queue_neighbours")
class QueueAndNeighboursObservation(Observation):
    """Queue lengths plus the total queue of each upstream neighbour junction.

    ## Description
    The ``queue`` observation followed by, for each compass side N, E, S, W, the total number of
    halting vehicles on the incoming lanes of the signalised junction that feeds this one from
    that side (0 where the side has no signalised neighbour, e.g. at the network's edge).

    ## Observation Space
    ``Box(0, inf, shape=(max_lanes + 4,), float32)``; units: vehicles.

    | index            | meaning                                   |
    |------------------|-------------------------------------------|
    | 0 .. max_lanes-1 | halting vehicles per own incoming lane    |
    | max_lanes + 0..3 | total halting at the N, E, S, W neighbour |
    """

    def space(self) -> spaces.Box:
        return spaces.Box(0.0, np.inf, shape=(self.layout.max_lanes + 4,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        totals = state.total_halting.astype(np.float32)
        neighbours = self.layout.neighbours
        upstream = np.where(neighbours >= 0, totals[np.maximum(neighbours, 0)], 0.0).astype(np.float32)
        return np.concatenate([state.halting.astype(np.float32), upstream], axis=1)


@register_observation("queue_phase")
class QueueAndPhaseObservation(Observation):
    """Queue lengths plus the current phase (one-hot) and the time it has been green.

    ## Description
    The ``queue`` observation followed by a one-hot vector of the agent's current green phase
    and the seconds since that green began, divided by 60. Without the phase an agent cannot
    tell which action extends (no yellow) and which changes (3 s of yellow, lost time).

    ## Observation Space
    ``Box(0, inf, shape=(max_lanes + max_actions + 1,), float32)``.

    | index                         | meaning                              | unit     |
    |-------------------------------|--------------------------------------|----------|
    | 0 .. max_lanes-1              | halting vehicles per incoming lane   | vehicles |
    | max_lanes .. +max_actions-1   | 1 for the current phase, else 0      | -        |
    | last                          | time in the current green / 60       | minutes  |
    """

    def space(self) -> spaces.Box:
        width = self.layout.max_lanes + self.layout.max_actions + 1
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        phase = np.eye(self.layout.max_actions, dtype=np.float32)[state.phase]
        minutes = (state.time_in_phase / 60.0).astype(np.float32)[:, None]
        return np.concatenate([state.halting.astype(np.float32), phase, minutes], axis=1)


@register_observation("queue_moving_phase")
class QueueMovingAndPhaseObservation(Observation):
    """Queue and moving vehicles per lane, plus the current phase and its time in green.

    ## Description
    ``queue_phase`` with, after the halting counts, the vehicles on each incoming lane that
    are moving (speed > 0.1 m/s): the approaching platoons a queue count cannot see yet, which
    SUMO's actuated and delay_based controllers do see through their detectors.

    ## Observation Space
    ``Box(0, inf, shape=(2 * max_lanes + max_actions + 1,), float32)``.

    | index                             | meaning                                   | unit     |
    |-----------------------------------|-------------------------------------------|----------|
    | 0 .. max_lanes-1                  | halting vehicles per incoming lane        | vehicles |
    | max_lanes .. 2*max_lanes-1        | moving vehicles per incoming lane         | vehicles |
    | 2*max_lanes .. +max_actions-1     | 1 for the current phase, else 0           | -        |
    | last                              | time in the current green / 60            | minutes  |
    """

    def space(self) -> spaces.Box:
        width = 2 * self.layout.max_lanes + self.layout.max_actions + 1
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        halting = state.halting.astype(np.float32)
        moving = (state.vehicles - state.halting).astype(np.float32)
        phase = np.eye(self.layout.max_actions, dtype=np.float32)[state.phase]
        minutes = (state.time_in_phase / 60.0).astype(np.float32)[:, None]
        return np.concatenate([halting, moving, phase, minutes], axis=1)


@register_observation("queue_moving_phase_demand")
class QueueMovingPhaseDemandObservation(QueueMovingAndPhaseObservation):
    """``queue_moving_phase`` with what each phase would serve.

    ## Description
    After ``queue_moving_phase``'s entries, for each of the agent's phases (its actions) the
    halting and the moving vehicles on the lanes its green serves (:attr:`AgentLayout.phase_lanes`:
    the incoming lanes its green links leave from, and their upstream lanes under the env
    option ``upstream``; each lane once per phase). The halting sum is the score
    longest-queue-first picks by. Per lane, a network shared by junctions of different shapes
    must learn each junction's lane-to-phase map from the padded lane entries; per phase, the
    entry that matters for action p sits at the same place for every junction (phase-level
    demand, as in MPLight and FRAP).

    ## Observation Space
    ``Box(0, inf, shape=(2 * max_lanes + 3 * max_actions + 1,), float32)``.

    | index                             | meaning                                        | unit     |
    |-----------------------------------|------------------------------------------------|----------|
    | 0 .. 2*max_lanes + max_actions    | ``queue_moving_phase``                         |          |
    | then max_actions entries          | halting vehicles on the lanes phase p serves   | vehicles |
    | then max_actions entries          | moving vehicles on the lanes phase p serves    | vehicles |

    Padding phases (an agent with fewer phases than ``max_actions``) read 0.
    """

    def space(self) -> spaces.Box:
        width = 2 * self.layout.max_lanes + 3 * self.layout.max_actions + 1
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        base = super().__call__(state)
        served = self.layout.phase_lanes  # (n_agents, max_actions, max_lanes)
        halting = np.einsum("apk,ak->ap", served, state.halting.astype(np.float32))
        moving = np.einsum("apk,ak->ap", served, (state.vehicles - state.halting).astype(np.float32))
        return np.concatenate([base, halting, moving], axis=1)


class _ThirdLaneBlockObservation(QueueMovingAndPhaseObservation):
    """``queue_moving_phase`` with one more per-lane block after the moving vehicles: the
    subclass's :meth:`lane_block`, shape (n_agents, max_lanes). Observation space
    ``Box(0, inf, shape=(3 * max_lanes + max_actions + 1,), float32)``."""

    def lane_block(self, state: TrafficState) -> np.ndarray:
        raise NotImplementedError

    def space(self) -> spaces.Box:
        width = 3 * self.layout.max_lanes + self.layout.max_actions + 1
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        base = super().__call__(state)
        lanes = 2 * self.layout.max_lanes
        block = self.lane_block(state).astype(np.float32)
        return np.concatenate([base[:, :lanes], block, base[:, lanes:]], axis=1)


@register_observation("queue_moving_wait_phase")
class QueueMovingWaitAndPhaseObservation(_ThirdLaneBlockObservation):
    """``queue_moving_phase`` with each incoming lane's waiting time.

    ## Description
    After the halting and moving vehicles per lane, the minutes the vehicles on each incoming
    lane have waited (SUMO's lane waiting time / 60): how long a queue has stood, which its
    length does not say. Then the phase and its time in green, as in ``queue_moving_phase``.

    ## Observation Space
    ``Box(0, inf, shape=(3 * max_lanes + max_actions + 1,), float32)``.

    | index                             | meaning                                   | unit     |
    |-----------------------------------|-------------------------------------------|----------|
    | 0 .. max_lanes-1                  | halting vehicles per incoming lane        | vehicles |
    | max_lanes .. 2*max_lanes-1        | moving vehicles per incoming lane         | vehicles |
    | 2*max_lanes .. 3*max_lanes-1      | waiting time per incoming lane / 60       | minutes  |
    | 3*max_lanes .. +max_actions-1     | 1 for the current phase, else 0           | -        |
    | last                              | time in the current green / 60            | minutes  |
    """

    reads = ("waiting",)

    def lane_block(self, state: TrafficState) -> np.ndarray:
        return state.waiting / 60.0


@register_observation("queue_moving_backlog_phase")
class QueueMovingBacklogAndPhaseObservation(QueueMovingAndPhaseObservation):
    """``queue_moving_phase`` with the insertion backlog on the agent's lanes.

    ## Description
    After the halting and moving vehicles per lane, one entry: the vehicles waiting to be
    inserted onto the edges of the agent's lanes (:attr:`marl_tsc.state.TrafficState.backlog`),
    the part of a queue at a network entry that no lane count sees (the lane is full, the rest
    waits outside). Then the phase and its time in green, as in ``queue_moving_phase``.
    Pairs with reward ``neg_queue_backlog``.

    ## Observation Space
    ``Box(0, inf, shape=(2 * max_lanes + 1 + max_actions + 1,), float32)``.

    | index                             | meaning                                   | unit     |
    |-----------------------------------|-------------------------------------------|----------|
    | 0 .. max_lanes-1                  | halting vehicles per incoming lane        | vehicles |
    | max_lanes .. 2*max_lanes-1        | moving vehicles per incoming lane         | vehicles |
    | 2*max_lanes                       | vehicles waiting to be inserted           | vehicles |
    | 2*max_lanes+1 .. +max_actions     | 1 for the current phase, else 0           | -        |
    | last                              | time in the current green / 60            | minutes  |
    """

    reads = ("backlog",)

    def space(self) -> spaces.Box:
        width = 2 * self.layout.max_lanes + 1 + self.layout.max_actions + 1
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        base = super().__call__(state)
        lanes = 2 * self.layout.max_lanes
        return np.concatenate([base[:, :lanes], state.backlog[:, None], base[:, lanes:]], axis=1)


@register_observation("queue_moving_near_phase")
class QueueMovingNearAndPhaseObservation(_ThirdLaneBlockObservation):
    """``queue_moving_phase`` with the vehicles near each stop line.

    ## Description
    After the halting and moving vehicles per lane, the vehicles (halting or moving) whose front
    is at most :data:`marl_tsc.state.NEAR_METRES` (100 m) before the end of each lane
    (:attr:`marl_tsc.state.TrafficState.near`): on a long lane, the platoon that reaches the
    stop line within a green, which a whole-lane count mixes with vehicles far away. It is what
    max_wave counts with its range. Then the phase and its time in green.

    ## Observation Space
    ``Box(0, inf, shape=(3 * max_lanes + max_actions + 1,), float32)``.

    | index                             | meaning                                      | unit     |
    |-----------------------------------|----------------------------------------------|----------|
    | 0 .. max_lanes-1                  | halting vehicles per incoming lane           | vehicles |
    | max_lanes .. 2*max_lanes-1        | moving vehicles per incoming lane            | vehicles |
    | 2*max_lanes .. 3*max_lanes-1      | vehicles within 100 m of the lane's end      | vehicles |
    | 3*max_lanes .. +max_actions-1     | 1 for the current phase, else 0              | -        |
    | last                              | time in the current green / 60               | minutes  |
    """

    reads = ("near",)

    def lane_block(self, state: TrafficState) -> np.ndarray:
        return state.near


@register_observation("queue_moving_out_phase")
class QueueMovingOutAndPhaseObservation(QueueMovingAndPhaseObservation):
    """``queue_moving_phase`` with the halting vehicles on each outgoing lane.

    ## Description
    After the halting and moving vehicles per incoming lane, the halting vehicles on each lane
    the junction's links lead to (its outgoing lanes, sorted; :attr:`AgentLayout.out_index`): a
    queue standing beyond the light, where a green would send vehicles into a full road. This is
    what max-pressure weighs against the incoming queue, and what the ``pressure`` reward
    subtracts. Then the phase and its time in green, as in ``queue_moving_phase``.

    ## Observation Space
    ``Box(0, inf, shape=(2 * max_lanes + max_out + max_actions + 1,), float32)``; ``max_out``:
    the most outgoing lanes of any agent (zero padding).

    | index                             | meaning                                   | unit     |
    |-----------------------------------|-------------------------------------------|----------|
    | 0 .. max_lanes-1                  | halting vehicles per incoming lane        | vehicles |
    | max_lanes .. 2*max_lanes-1        | moving vehicles per incoming lane         | vehicles |
    | 2*max_lanes .. +max_out-1         | halting vehicles per outgoing lane        | vehicles |
    | then max_actions entries          | 1 for the current phase, else 0           | -        |
    | last                              | time in the current green / 60            | minutes  |
    """

    def space(self) -> spaces.Box:
        width = 2 * self.layout.max_lanes + self.layout.out_index.shape[1] + self.layout.max_actions + 1
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        base = super().__call__(state)
        lanes = 2 * self.layout.max_lanes
        out = state.outgoing_halting.astype(np.float32)
        return np.concatenate([base[:, :lanes], out, base[:, lanes:]], axis=1)


def junction_ids(layout: AgentLayout) -> np.ndarray:
    """One-hot agent indices, shape (n_agents, n_agents), float32: row a is 1 at column a."""
    return np.eye(len(layout.agents), dtype=np.float32)


class WithJunctionId(Observation):
    """Any observation followed by a one-hot of the agent's index (env option ``junction_id``).

    ## Description
    For one network shared by all agents: the first layer's weights on the one-hot are a
    learned embedding of each junction, added to the first hidden layer, so the shared network
    can act differently at junctions whose observations look alike. The index is the agent's
    position in ``env.possible_agents``, so a model is tied to the network it was trained on
    (as any model whose observation pads to that network's largest junction is).

    ## Observation Space
    ``Box(0, inf, shape=(dim + n_agents,), float32)``: the wrapped observation's ``dim`` entries,
    then ``n_agents`` entries, 1 at the agent's own index, else 0.
    """

    def __init__(self, inner: Observation) -> None:
        super().__init__(inner.layout)
        self.inner = inner
        self.name = f"{inner.name}+junction_id"
        self.reads = inner.reads

    def space(self) -> spaces.Box:
        width = self.inner.space().shape[0] + len(self.layout.agents)
        return spaces.Box(0.0, np.inf, shape=(width,), dtype=np.float32)

    def __call__(self, state: TrafficState) -> np.ndarray:
        return np.concatenate([self.inner(state), junction_ids(self.layout)], axis=1)
