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
    """Base class: subclasses set ``space`` in ``__init__`` and implement ``__call__``."""

    name = ""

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
