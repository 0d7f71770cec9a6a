"""Per-decision snapshots of the traffic, batched over agents.

:class:`AgentLayout` says which watched lanes belong to which agent (padded to the largest
junction); :class:`TrafficState` is what observations and rewards are computed from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marl_tsc.topology import Network


@dataclass(frozen=True, eq=False)
class AgentLayout:
    """Agents and their incoming lanes, as index arrays into the simulation's watched lanes.

    Attributes:
        agents: agent ids (traffic light ids), in the env's order.
        lanes: the watched lanes, the order of simulator reads: every agent's incoming lanes
            first (``lanes[:n_incoming]``), then the outgoing lanes that are nobody's incoming.
        lane_index: shape (n_agents, max_lanes); ``lanes[lane_index[a, k]]`` is agent a's k-th
            incoming lane (padding entries point at lane 0 and are masked out).
        lane_mask: shape (n_agents, max_lanes), bool; True where the entry is a real lane.
        n_actions: shape (n_agents,); number of selectable phases per agent.
        n_incoming: the first ``n_incoming`` watched lanes are incoming lanes.
        neighbours: shape (n_agents, 4), int; for each compass side N, E, S, W the index of the
            agent whose junction feeds this one from that side, -1 where none does.
    """

    agents: tuple[str, ...]
    lanes: tuple[str, ...]
    lane_index: np.ndarray
    lane_mask: np.ndarray
    n_actions: np.ndarray
    n_incoming: int
    neighbours: np.ndarray

    @classmethod
    def build(cls, network: Network, agents: tuple[str, ...], n_actions: list[int]) -> AgentLayout:
        incoming = tuple(dict.fromkeys(lane for a in agents for lane in network.junctions[a].incoming_lanes))
        outgoing = sorted(
            {lane for a in agents for lane in network.junctions[a].outgoing_lanes} - set(incoming)
        )
        lanes = (*incoming, *outgoing)
        position = {lane: i for i, lane in enumerate(lanes)}
        per_agent = [network.junctions[a].incoming_lanes for a in agents]
        width = max(len(x) for x in per_agent)
        index = np.zeros((len(agents), width), dtype=np.int64)
        mask = np.zeros((len(agents), width), dtype=bool)
        for row, agent_lanes in enumerate(per_agent):
            index[row, : len(agent_lanes)] = [position[lane] for lane in agent_lanes]
            mask[row, : len(agent_lanes)] = True
        neighbours = np.full((len(agents), 4), -1, dtype=np.int64)
        row_of = {agent: row for row, agent in enumerate(agents)}
        for row, agent in enumerate(agents):
            for link in network.junctions[agent].links:
                upstream = network.edges[link.from_edge][0]
                if upstream in row_of:
                    neighbours[row, "NESW".index(link.approach)] = row_of[upstream]
        actions = np.asarray(n_actions, dtype=np.int64)
        return cls(agents, lanes, index, mask, actions, len(incoming), neighbours)

    @property
    def max_lanes(self) -> int:
        return int(self.lane_index.shape[1])

    @property
    def max_actions(self) -> int:
        return int(self.n_actions.max())

    def gather(self, per_lane: np.ndarray) -> np.ndarray:
        """Per-lane values (n_lanes,) -> per-agent padded rows (n_agents, max_lanes), zeros in padding."""
        return np.where(self.lane_mask, per_lane[self.lane_index], 0)


@dataclass(frozen=True, eq=False)
class TrafficState:
    """The traffic at one decision step.

    Attributes:
        time: simulation time in seconds.
        halting: shape (n_agents, max_lanes), float32; halting vehicles (speed <= 0.1 m/s) per
            incoming lane, zero in padding.
        vehicles: shape (n_agents, max_lanes), float32; vehicles per incoming lane.
        phase: shape (n_agents,), int; index of the current green phase.
        time_in_phase: shape (n_agents,), float32; seconds since the current green began.
        waiting: shape (n_agents, max_lanes), float32; seconds the vehicles on each incoming
            lane have waited (:attr:`marl_tsc.sim.LaneReading.waiting`); None unless the
            observation or reward reads it (``reads = ("waiting",)``).
    """

    time: float
    halting: np.ndarray
    vehicles: np.ndarray
    phase: np.ndarray
    time_in_phase: np.ndarray
    waiting: np.ndarray | None = None

    @property
    def total_halting(self) -> np.ndarray:
        """L per agent: total halting vehicles on its incoming lanes, shape (n_agents,)."""
        return self.halting.sum(axis=1)
