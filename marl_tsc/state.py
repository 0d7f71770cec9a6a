"""Per-decision snapshots of the traffic, batched over agents.

:class:`AgentLayout` says which watched lanes belong to which agent (padded to the largest
junction); :class:`TrafficState` is what observations and rewards are computed from.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from marl_tsc.topology import Network, SignalJunction

NEAR_METRES = 100.0
"""How far before a lane's end :attr:`TrafficState.near` counts vehicles, metres: the range
tuned max_wave chose on RESCO's grid4x4 and arterial4x4 (docs/ablation.md)."""


@dataclass(frozen=True, eq=False)
class AgentLayout:
    """Agents and their incoming lanes, as index arrays into the simulation's watched lanes.

    Attributes:
        agents: agent ids (traffic light ids), in the env's order.
        lanes: the watched lanes, the order of simulator reads: every agent's incoming lanes
            first (``lanes[:n_incoming]``), then the outgoing lanes that are nobody's incoming,
            then the upstream lanes (env option ``upstream``) that are neither.
        lane_index: shape (n_agents, max_lanes); ``lanes[lane_index[a, k]]`` is agent a's k-th
            lane: its incoming lanes, then its upstream lanes (padding entries point at lane 0
            and are masked out).
        lane_mask: shape (n_agents, max_lanes), bool; True where the entry is a real lane.
        n_actions: shape (n_agents,); number of selectable phases per agent.
        n_incoming: the first ``n_incoming`` watched lanes are incoming lanes.
        neighbours: shape (n_agents, 4), int; for each compass side N, E, S, W the index of the
            agent whose junction feeds this one from that side, -1 where none does.
        out_index: shape (n_agents, max_out); ``lanes[out_index[a, k]]`` is agent a's k-th
            outgoing lane (the lanes its controlled links lead to, sorted; padding points at
            lane 0 and is masked out).
        out_mask: shape (n_agents, max_out), bool; True where the entry is a real lane.
        phase_lanes: shape (n_agents, max_actions, max_lanes), float32; 1 where agent a's phase
            p serves its k-th lane: an incoming lane that one of the phase's green links leaves
            from, or an upstream lane feeding such a lane's edge (:func:`upstream_feeds`); each
            lane once per phase, as longest-queue-first counts them. Zero for padding.
        edges: the edges of the agents' lanes (incoming, then upstream), each once, in the order
            found.
        edge_rows: shape (n_agents, n_edges), float32; 1 where ``edges[e]`` holds one of agent
            a's lanes (incoming or upstream), so ``edge_rows @ per_edge`` sums per agent.
    """

    agents: tuple[str, ...]
    lanes: tuple[str, ...]
    lane_index: np.ndarray
    lane_mask: np.ndarray
    n_actions: np.ndarray
    n_incoming: int
    neighbours: np.ndarray
    out_index: np.ndarray
    out_mask: np.ndarray
    phase_lanes: np.ndarray
    edges: tuple[str, ...]
    edge_rows: np.ndarray

    @classmethod
    def build(
        cls,
        network: Network,
        agents: tuple[str, ...],
        greens: list[tuple[frozenset[int], ...]],
        upstream: float = 0.0,
    ) -> AgentLayout:
        """The layout of ``agents``, whose phases (the actions) green the link indices of
        ``greens[a]``; ``upstream`` > 0 (metres) adds to each agent's lanes the lanes that feed
        its approaches from up to that far upstream (:func:`upstream_lanes`)."""
        incoming = tuple(dict.fromkeys(lane for a in agents for lane in network.junctions[a].incoming_lanes))
        outgoing = sorted(
            {lane for a in agents for lane in network.junctions[a].outgoing_lanes} - set(incoming)
        )
        walks = {a: _walk_upstream(network, a, upstream) if upstream > 0 else [] for a in agents}
        feeding = {a: tuple(lane for _, lane in walks[a]) for a in agents}  # upstream_lanes, walked once
        extra = [lane for a in agents for lane in feeding[a] if lane not in incoming and lane not in outgoing]
        lanes = (*incoming, *outgoing, *dict.fromkeys(extra))
        position = {lane: i for i, lane in enumerate(lanes)}
        index, mask = _padded_rows(
            [(*network.junctions[a].incoming_lanes, *feeding[a]) for a in agents], position
        )
        out_index, out_mask = _padded_rows([network.junctions[a].outgoing_lanes for a in agents], position)
        neighbours = np.full((len(agents), 4), -1, dtype=np.int64)
        row_of = {agent: row for row, agent in enumerate(agents)}
        for row, agent in enumerate(agents):
            for link in network.junctions[agent].links:
                source = network.edges[link.from_edge][0]  # the junction the link's edge comes from
                if source in row_of:
                    neighbours[row, "NESW".index(link.approach)] = row_of[source]
        actions = np.asarray([len(g) for g in greens], dtype=np.int64)
        served = np.zeros((len(agents), int(actions.max()), index.shape[1]), dtype=np.float32)
        for row, agent in enumerate(agents):
            junction = network.junctions[agent]
            column = {lane: k for k, lane in enumerate((*junction.incoming_lanes, *feeding[agent]))}
            feeds = _feeds_of(walks[agent])  # upstream_feeds, from the same walk
            for p, green in enumerate(greens[row]):
                lanes_served = {junction.link_at[i].from_lane for i in green}
                for lane in (*lanes_served, *feeding_lanes(junction, green, feeds)):
                    served[row, p, column[lane]] = 1.0
        own = [(*network.junctions[a].incoming_lanes, *feeding[a]) for a in agents]
        edges = tuple(dict.fromkeys(network.lanes[lane].edge for lanes_of in own for lane in lanes_of))
        edge_rows = np.zeros((len(agents), len(edges)), dtype=np.float32)
        column_of = {edge: e for e, edge in enumerate(edges)}
        for row, lanes_of in enumerate(own):
            for lane in lanes_of:
                edge_rows[row, column_of[network.lanes[lane].edge]] = 1.0
        return cls(
            agents,
            lanes,
            index,
            mask,
            actions,
            len(incoming),
            neighbours,
            out_index,
            out_mask,
            served,
            edges,
            edge_rows,
        )

    @property
    def max_lanes(self) -> int:
        return int(self.lane_index.shape[1])

    @property
    def max_actions(self) -> int:
        return int(self.n_actions.max())

    def gather(self, per_lane: np.ndarray) -> np.ndarray:
        """Per-lane values (n_lanes,) -> per-agent padded rows (n_agents, max_lanes), zeros in padding."""
        return np.where(self.lane_mask, per_lane[self.lane_index], 0)

    def gather_outgoing(self, per_lane: np.ndarray) -> np.ndarray:
        """Per-lane values (n_lanes,) -> each agent's outgoing lanes (n_agents, max_out), zeros in padding."""
        return np.where(self.out_mask, per_lane[self.out_index], 0)

    @cached_property
    def padded_index(self) -> tuple[np.ndarray, np.ndarray]:
        """(:attr:`lane_index`, :attr:`out_index`) with padding pointing at lane ``n_lanes``: one
        zero column past the watched lanes, so a single take fills rows and padding at once
        (:meth:`gather_stack`)."""
        n_lanes = len(self.lanes)
        return np.where(self.lane_mask, self.lane_index, n_lanes), np.where(
            self.out_mask, self.out_index, n_lanes
        )

    def gather_stack(self, *per_lane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Several per-lane quantities, each (n_lanes,), in one take: -> their agent rows, shape
        (len(per_lane), n_agents, max_lanes), and the first one's outgoing rows, shape
        (n_agents, max_out); float32, zeros in padding (as :meth:`gather` and
        :meth:`gather_outgoing`, cast)."""
        stacked = np.zeros((len(per_lane), len(self.lanes) + 1), dtype=np.float32)
        for row, values in enumerate(per_lane):
            stacked[row, :-1] = values
        own, out = self.padded_index
        return stacked.take(own, axis=1), stacked[0].take(out)


def _padded_rows(rows: list[tuple[str, ...]], position: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
    """Lane ids per agent -> (index into the watched lanes, mask), both (n_agents, widest row)."""
    width = max(len(row) for row in rows)
    index = np.zeros((len(rows), width), dtype=np.int64)
    mask = np.zeros((len(rows), width), dtype=bool)
    for r, lanes in enumerate(rows):
        index[r, : len(lanes)] = [position[lane] for lane in lanes]
        mask[r, : len(lanes)] = True
    return index, mask


def upstream_lanes(network: Network, agent: str, metres: float) -> tuple[str, ...]:
    """The lanes that feed ``agent``'s incoming edges from up to ``metres`` upstream: walking
    back edge by edge from each incoming edge's start, through junctions without a signal only
    (a signalised junction's approaches are its own), never onto the opposite direction of the
    same road (a U-turn), while the distance walked is below
    ``metres``; in the order found (approach by approach, nearest first, lanes from the
    rightmost). A short incoming edge (real networks have some under 1 m) then still shows the
    queue standing behind it."""
    return tuple(lane for _, lane in _walk_upstream(network, agent, metres))


def upstream_feeds(network: Network, agent: str, metres: float) -> dict[str, tuple[str, ...]]:
    """The lanes of :func:`upstream_lanes`, grouped by the incoming edge of ``agent`` they feed
    (incoming edge id -> lanes, in the order found); a lane reached from two approaches belongs
    to the first. Edges with no upstream lane within ``metres`` are left out."""
    return _feeds_of(_walk_upstream(network, agent, metres))


def _feeds_of(walk: list[tuple[str, str]]) -> dict[str, tuple[str, ...]]:
    """A walk's (incoming edge, lane) pairs grouped by incoming edge, in the order found."""
    feeds: dict[str, list[str]] = {}
    for edge, lane in walk:
        feeds.setdefault(edge, []).append(lane)
    return {edge: tuple(lanes) for edge, lanes in feeds.items()}


def feeding_lanes(
    junction: SignalJunction, green: frozenset[int], feeds: dict[str, tuple[str, ...]]
) -> tuple[str, ...]:
    """The upstream lanes (``feeds``: :func:`upstream_feeds`) that feed the edges the links of
    ``green`` (link indices) leave from: the queue behind what that green serves, each lane once."""
    edges = dict.fromkeys(junction.link_at[index].from_edge for index in sorted(green))
    return tuple(dict.fromkeys(lane for edge in edges for lane in feeds.get(edge, ())))


def _walk_upstream(network: Network, agent: str, metres: float) -> list[tuple[str, str]]:
    """(incoming edge the walk started from, lane found) in the order of :func:`upstream_lanes`."""
    signalised = {network.edges[link.from_edge][1] for j in network.junctions.values() for link in j.links}
    lanes_of = network.lanes_of_edge
    own = network.junctions[agent].incoming_lanes
    found: list[tuple[str, str]] = []
    seen = {network.lanes[lane].edge for lane in own}
    roots = dict.fromkeys(network.lanes[lane].edge for lane in own)
    frontier = [(edge, edge, 0.0) for edge in roots]
    while frontier:
        root, edge, walked = frontier.pop(0)
        if network.edges[edge][0] in signalised:
            continue  # the edge starts at a signal: what feeds it is that signal's
        start, end = network.edges[edge]
        for before in network.predecessors.get(edge, ()):
            turning = network.edges[before] == (end, start)  # the opposite direction (a U-turn)
            if before in seen or before.startswith(":") or turning or walked >= metres:
                continue
            seen.add(before)
            lanes = lanes_of.get(before, ())
            found += [(root, lane.id) for lane in lanes]
            frontier.append((root, before, walked + max((lane.length for lane in lanes), default=0.0)))
    return found


@dataclass(frozen=True, eq=False)
class TrafficState:
    """The traffic at one decision step.

    Attributes:
        time: simulation time in seconds.
        halting: shape (n_agents, max_lanes), float32; halting vehicles (speed <= 0.1 m/s) per
            lane of the agent (its incoming lanes, then any upstream lanes), zero in padding.
        vehicles: shape (n_agents, max_lanes), float32; vehicles per lane of the agent.
        phase: shape (n_agents,), int; index of the current green phase.
        time_in_phase: shape (n_agents,), float32; seconds since the current green began.
        waiting: shape (n_agents, max_lanes), float32; seconds the vehicles on each lane of the
            agent have waited (:attr:`marl_tsc.sim.LaneReading.waiting`); None unless the
            observation or reward reads it (``reads = ("waiting",)``).
        outgoing_halting: shape (n_agents, max_out), float32; halting vehicles on each outgoing
            lane of the agent (:attr:`AgentLayout.out_index`), zero in padding; None where the
            state was built without it.
        backlog: shape (n_agents,), float32; vehicles waiting to be inserted onto the edges of
            the agent's lanes (:meth:`marl_tsc.sim.Simulation.read_backlog`): the queue at a
            network entry that has spilled out of the network; None unless the observation or
            reward reads it (``reads = ("backlog",)``).
        near: shape (n_agents, max_lanes), float32; vehicles, halting or moving, whose front is
            at most :data:`NEAR_METRES` before the end of each lane of the agent (its stop line,
            for an incoming lane; :meth:`marl_tsc.sim.Simulation.vehicles_near_end`), zero in
            padding; None unless the observation or reward reads it (``reads = ("near",)``).
    """

    time: float
    halting: np.ndarray
    vehicles: np.ndarray
    phase: np.ndarray
    time_in_phase: np.ndarray
    waiting: np.ndarray | None = None
    outgoing_halting: np.ndarray | None = None
    backlog: np.ndarray | None = None
    near: np.ndarray | None = None

    @property
    def total_halting(self) -> np.ndarray:
        """L per agent: total halting vehicles on its incoming lanes, shape (n_agents,)."""
        return self.halting.sum(axis=1)
