"""Episode metrics, computed once, here, from the per-second simulator reads.

Definitions (per episode; "incoming lanes" are the incoming lanes of all controlled junctions):

| metric          | definition                                                          | unit          |
|-----------------|---------------------------------------------------------------------|---------------|
| ``avg_queue``   | mean over simulated seconds of halting vehicles per incoming lane   | vehicles/lane |
| ``avg_wait``    | halting vehicle-seconds on incoming lanes / vehicles that entered   | s per vehicle |
| ``time_loss``   | mean SUMO time loss of the vehicles that arrived (tripinfo)         | s per vehicle |
| ``delay``       | RESCO-style: time loss + departure delay over every scheduled       | s per vehicle |
|                 | vehicle, arrived, driving or never inserted (:meth:`Simulation.delay`) |            |
| ``travel_time`` | scheduled departure to arrival (or to the episode's end), over      | s per vehicle |
|                 | every scheduled vehicle, from SUMO's trip records                    |               |
| ``waiting_time``| seconds stopped (speed < 0.1 m/s) on the way + departure delay, over | s per vehicle |
|                 | every scheduled vehicle, from SUMO's trip records                    |               |
| ``throughput``  | vehicles that reached their destination                             | vehicles      |
| ``departed``    | vehicles that entered the network                                   | vehicles      |
| ``final_queue`` | halting vehicles on incoming lanes at the last second (gridlock)    | vehicles      |
| ``teleports``   | vehicles SUMO teleported. With teleports off (the default) only     | vehicles      |
|                 | after a collision: SUMO's ``--collision.action teleport`` default    |               |
| ``collisions``  | vehicles in collisions (two per collision)                          | vehicles      |
| ``deadlocked``  | vehicles in deadlock rings: the most found at any check, every      | vehicles      |
|                 | :data:`DEADLOCK_CHECK_S` s, of vehicles standing over that long,     |               |
|                 | each the leader of the next (:meth:`Simulation.waiting_rings`); 0:  |               |
|                 | none formed. With teleports off a ring stands to the episode's end,  |               |
|                 | unless env option ``release_rings`` breaks it                       |               |
| ``released``    | vehicles moved on to break deadlock rings (env option               | vehicles      |
|                 | ``release_rings``, :meth:`Simulation.release_ring`); 0 without it    |               |
| ``seconds``     | simulated seconds                                                   | s             |

Halting means speed <= 0.1 m/s (SUMO's halting threshold), the paper's queue definition.

Which numbers are independent: ``avg_queue``, ``avg_wait`` and ``waiting_time`` are one
measurement, stopped time: halting vehicle-seconds, counted per lane (divided by lane-seconds, or
by vehicles entered, which common random numbers keep nearly equal across controllers) or per
vehicle from SUMO's trip records (measured on the paper intersection: improvements over every
baseline agree to 0.1 percentage point between ``avg_queue`` and ``waiting_time``).
``waiting_time`` still matters where vehicles wait at a network's entries, which no lane count
sees. ``delay``, ``travel_time`` and ``time_loss`` are the second family, time lost against free
flow (slowing as well as stopping; ``delay`` and ``travel_time`` differ by each trip's free-flow
time, the same for every controller on the same arrivals). A claim names the families it rests
on: stopped time (``avg_queue``) and time loss (``delay``); two metrics of one family count once.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

from marl_tsc.sim import StepTotals

DEADLOCK_CHECK_S = 60
"""s: how often the env looks for deadlock rings, and how long their vehicles must have stood."""


@dataclass
class EpisodeMetrics:
    """Accumulates one episode's totals; :meth:`summary` turns them into the metrics above.

    Args:
        n_lanes: number of incoming lanes the queue is averaged over (the lanes whose halting
            vehicles :attr:`marl_tsc.sim.StepCounts.queue` sums).
    """

    n_lanes: int
    totals: StepTotals = field(default_factory=StepTotals)
    """the episode's per-second counts so far, summed"""
    deadlocked: int = 0
    """the most vehicles found in deadlock rings at one check so far"""
    released: int = 0
    """vehicles moved on so far to break deadlock rings (env option ``release_rings``)"""

    def add(self, totals: StepTotals) -> None:
        """Count a run of simulated seconds (:meth:`marl_tsc.sim.Simulation.advance`)."""
        self.totals.merge(totals)

    def add_rings(self, rings: list[list[str]]) -> None:
        """Count one check's deadlock rings (:meth:`marl_tsc.sim.Simulation.waiting_rings`)."""
        self.deadlocked = max(self.deadlocked, sum(map(len, rings)))

    def summary(
        self,
        time_loss: float,
        delay: float = float("nan"),
        travel_time: float = float("nan"),
        waiting_time: float = float("nan"),
    ) -> dict[str, float]:
        """The metrics table above; ``time_loss``, ``delay``, ``travel_time`` and
        ``waiting_time`` come from SUMO's trip records
        (:meth:`marl_tsc.sim.Simulation.trip_statistics`, :meth:`~marl_tsc.sim.Simulation.trip_totals`)."""
        t = self.totals
        halting = float(t.halting_vehicle_seconds)
        return {
            "avg_queue": halting / max(1, t.seconds * self.n_lanes),
            "avg_wait": halting / max(1, t.departed),
            "time_loss": float(time_loss),
            "delay": float(delay),
            "travel_time": float(travel_time),
            "waiting_time": float(waiting_time),
            "throughput": float(t.arrived),
            "departed": float(t.departed),
            "final_queue": float(t.last_queue),
            "teleports": float(t.teleports),
            "collisions": float(t.collisions),
            "deadlocked": float(self.deadlocked),
            "released": float(self.released),
            "seconds": float(t.seconds),
        }


METRIC_NAMES: tuple[str, ...] = tuple(EpisodeMetrics(n_lanes=1).summary(0.0))
"""The names of the metrics above, in :meth:`EpisodeMetrics.summary`'s order."""

PROFILE_KEYS = ("wall_s", "sim_seconds_per_s", "sumo_s")
"""Timing columns of training logs and evaluation rows (wall seconds, simulated seconds per wall
second, wall seconds inside SUMO's step): a profile, not a result; identical runs differ in them."""


def without_profile(row: dict[str, Any]) -> dict[str, Any]:
    """``row`` without its :data:`PROFILE_KEYS` (to compare the results of two runs)."""
    return {k: v for k, v in row.items() if k not in PROFILE_KEYS}


GRIDLOCK_QUEUE = 2.0
"""veh/lane: a model (or run) whose mean ``avg_queue`` exceeds this counts as gridlocked; the
paper's controllers stay below 1.5 on every pattern (Table IV), so 2 is well past any working
policy on its intersection."""


def gridlocked(avg_queue: float) -> bool:
    """Whether a mean queue (veh/lane) means gridlock (:data:`GRIDLOCK_QUEUE`)."""
    return avg_queue > GRIDLOCK_QUEUE


class EpisodeStatistics(dict):
    """``infos[agent]["episode"]`` at the end of an episode: Gymnasium's convention
    (``RecordEpisodeStatistics``, Stable-Baselines3's monitors) ``{"r": return, "l": decision
    steps, "t": seconds}``, so wrappers that read it work. ``t`` is the episode's simulated
    seconds, not wall time as in those wrappers: infos stay the same for the same seed.

    Deprecated: marl_tsc's metrics used to live under ``"episode"``; they are now under
    ``infos[agent]["metrics"]``. Reading a metric from here (``info["episode"]["avg_queue"]``)
    still works, with a DeprecationWarning, until 0.3.0 (CHANGELOG.md).
    """

    def __init__(self, r: float, l: int, t: float, metrics: dict[str, float]) -> None:  # noqa: E741
        super().__init__(r=r, l=l, t=t)
        self._metrics = metrics

    def __missing__(self, key: str) -> float:
        if key in self._metrics:
            warnings.warn(
                f"infos[agent]['episode'][{key!r}] is deprecated: read infos[agent]['metrics'][{key!r}]",
                DeprecationWarning,
                stacklevel=2,
            )
            return self._metrics[key]
        raise KeyError(key)
