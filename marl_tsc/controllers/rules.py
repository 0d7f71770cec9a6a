"""Rule-based controllers that choose among the env's phases under the same rules as the learning
agent (delta-second decisions, yellow on change): max-pressure, max-wave, longest-queue-first,
random."""

from __future__ import annotations

from typing import Any

import numpy as np

from marl_tsc.controllers.base import Controller, ControllerError
from marl_tsc.state import feeding_lanes, upstream_feeds


def _choose(scores: np.ndarray, current: int, mask: np.ndarray) -> int:
    """Highest score among the phases ``mask`` allows (env option ``min_green`` may allow only
    the current one); the current phase wins ties (no needless yellow), then the lowest index."""
    scores = np.where(mask[: len(scores)] > 0, scores, -np.inf)
    best = scores.max()
    if scores[current] >= best - 1e-9:
        return current
    return int(np.flatnonzero(scores >= best - 1e-9)[0])


class _PhaseScorer(Controller):
    """Shared set-up: per agent, a (n_phases, n_watched_lanes) weight matrix W so that the score
    of every phase is ``W @ lane_values``.

    ``upstream``: also count, once per phase, the vehicles on the lanes that feed each incoming
    edge the phase serves (a green link leaves from it) through unsignalised junctions: the
    lanes the env watches under its option ``upstream`` (metres), as RESCO's hand-picked lane
    sets do. It needs an env with ``upstream`` > 0."""

    def __init__(self, upstream: bool = False) -> None:
        if not isinstance(upstream, bool):
            raise ControllerError(f"{self.name}: upstream must be true or false, got {upstream!r}")
        self.upstream = upstream

    def check(self, env: Any) -> None:
        if self.upstream and env.options.upstream <= 0:
            raise ControllerError(
                f"{self.name}: upstream=true counts the lanes the env watches upstream; "
                "set the env option 'upstream' (metres) > 0"
            )

    def reset(self, env: Any, seed: int) -> None:
        super().reset(env, seed)
        position = {lane: i for i, lane in enumerate(env.layout.lanes)}
        self._weights = {}
        for agent in env.possible_agents:
            junction = env.network.junctions[agent]
            feeds = upstream_feeds(env.network, agent, env.options.upstream) if self.upstream else {}
            weights = np.zeros((len(env.phases[agent]), len(env.layout.lanes)))
            for p, phase in enumerate(env.phases[agent]):
                self._fill(weights[p], phase.green, junction, position)
                for lane in feeding_lanes(junction, phase.green, feeds):
                    weights[p, position[lane]] += 1.0
            self._weights[agent] = weights

    def _fill(self, row: np.ndarray, green: frozenset[int], junction: Any, position: dict) -> None:
        raise NotImplementedError

    def _values(self) -> np.ndarray:
        raise NotImplementedError

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, int]:
        values = self._values()
        return {
            a: _choose(self._weights[a] @ values, infos[a]["phase"], infos[a]["action_mask"])
            for a in observations
        }


class MaxPressure(_PhaseScorer):
    """Max-pressure (Varaiya 2013): pick the phase with the largest pressure.

    Pressure of a phase, by ``weighting``:

    - ``"link"`` (default): sum over its green links of (vehicles on the link's incoming lane -
      vehicles on its outgoing lane); a lane shared by two green movements (through + right)
      counts twice, which favours phases that serve shared lanes over left-turn phases;
    - ``"movement"``: the same per movement, with each incoming lane's vehicles split evenly
      over the movements that leave it (each incoming lane counts once in all);
    - ``"lane"``: per green incoming lane, its vehicles minus the mean over its green movements'
      outgoing lanes.

    Vehicle counts on 150 m lanes stand in for queue lengths. Decisions every delta seconds
    with the same yellow as the learning agent. ``upstream``: see :class:`_PhaseScorer` (the
    feeding lanes add to the incoming side).
    """

    name = "max_pressure"
    WEIGHTINGS = ("link", "movement", "lane")

    def __init__(self, weighting: str = "link", upstream: bool = False) -> None:
        super().__init__(upstream)
        if weighting not in self.WEIGHTINGS:
            raise ControllerError(
                f"max_pressure: unknown weighting {weighting!r}; expected one of {list(self.WEIGHTINGS)}"
            )
        self.weighting = weighting

    def _fill(self, row: np.ndarray, green: frozenset[int], junction: Any, position: dict) -> None:
        leaving: dict[str, int] = {}
        for link in junction.links:
            leaving[link.from_lane] = leaving.get(link.from_lane, 0) + 1
        served: dict[str, list[str]] = {}
        for index in green:
            link = junction.link_at[index]
            served.setdefault(link.from_lane, []).append(link.to_lane)
        for lane, targets in served.items():
            if self.weighting == "link":
                inflow, outflow = float(len(targets)), 1.0
            elif self.weighting == "movement":
                inflow, outflow = len(targets) / leaving[lane], 1.0
            else:
                inflow, outflow = 1.0, 1.0 / len(targets)
            row[position[lane]] += inflow
            for target in targets:
                row[position[target]] -= outflow

    def _values(self) -> np.ndarray:
        return self.env.reading.vehicles.astype(float)


class LongestQueueFirst(_PhaseScorer):
    """Longest-queue-first (greedy): pick the phase whose green serves the most halting vehicles
    (each incoming lane counted once per phase). Same delta and yellow as the learning agent.
    ``upstream``: see :class:`_PhaseScorer` (halting vehicles on the feeding lanes count too)."""

    name = "lqf"

    def _fill(self, row: np.ndarray, green: frozenset[int], junction: Any, position: dict) -> None:
        for lane in {junction.link_at[index].from_lane for index in green}:
            row[position[lane]] = 1.0

    def _values(self) -> np.ndarray:
        return self.env.reading.halting.astype(float)


class MaxWave(_PhaseScorer):
    """Max-wave (RESCO's "greedy" baseline): pick the phase whose green serves the most vehicles,
    halting or approaching, within ``range_m`` metres of the stop line (each incoming lane
    counted once per phase; ``None``: the whole lane). A phase stays until it has been green
    ``min_green`` seconds; the current phase wins ties. Same delta and yellow as the learning
    agent. ``upstream``: see :class:`_PhaseScorer` (the feeding lanes count within the same
    range of their own end)."""

    name = "max_wave"

    def __init__(self, range_m: float | None = 200.0, min_green: float = 0.0, upstream: bool = False) -> None:
        super().__init__(upstream)
        if range_m is not None and (
            isinstance(range_m, bool) or not isinstance(range_m, (int, float)) or range_m <= 0
        ):
            raise ControllerError(
                f"max_wave: range_m must be metres > 0 or null (whole lane), got {range_m!r}"
            )
        if isinstance(min_green, bool) or not isinstance(min_green, (int, float)) or min_green < 0:
            raise ControllerError(f"max_wave: min_green must be seconds >= 0, got {min_green!r}")
        self.range_m = None if range_m is None else float(range_m)
        self.min_green = float(min_green)

    def reset(self, env: Any, seed: int) -> None:
        super().reset(env, seed)
        self._green_since: dict[str, tuple[int, float]] = {}
        weighted = np.any([w.any(axis=0) for w in self._weights.values()], axis=0)
        self._counted = np.flatnonzero(weighted)  # lanes some phase's weights use; others unread

    def _fill(self, row: np.ndarray, green: frozenset[int], junction: Any, position: dict) -> None:
        for lane in {junction.link_at[index].from_lane for index in green}:
            row[position[lane]] = 1.0

    def _values(self) -> np.ndarray:
        if self.range_m is None:
            return self.env.reading.vehicles.astype(float)
        return self.env.simulation.vehicles_near_end(self.range_m, self._counted).astype(float)

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, int]:
        values = self._values()
        actions = {}
        for agent in observations:
            phase, now = infos[agent]["phase"], infos[agent]["time"]
            if self._green_since.get(agent, (None, 0.0))[0] != phase:
                self._green_since[agent] = (phase, now)
            held = now - self._green_since[agent][1]
            if phase >= 0 and held < self.min_green:
                actions[agent] = phase  # not yet its minimum green
            else:
                actions[agent] = _choose(self._weights[agent] @ values, phase, infos[agent]["action_mask"])
        return actions


class RandomController(Controller):
    """Uniformly random valid phase every decision step (a floor for sanity); seeded per run."""

    name = "random"

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, int]:
        return {a: int(self.rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in observations}
