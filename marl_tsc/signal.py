"""Signal phases and the phase machine: pure Python, no simulator.

A :class:`Phase` is a set of controlled links shown green. :func:`paper_phases` builds the paper's
8 phases (Fig. 2) from a junction's movements; :class:`PhaseMachine` applies the paper's action rule
(section III-B): choosing the current phase extends it by delta seconds; choosing another phase
first shows yellow, for ``yellow`` seconds, on exactly the links that lose green, then the new phase.
"""

from __future__ import annotations

from dataclasses import dataclass

from marl_tsc.topology import LEFT, RIGHT, THROUGH, SignalJunction

GREEN, YELLOW, RED = "G", "y", "r"


@dataclass(frozen=True)
class Phase:
    """A signal phase: ``name`` and the link indices that are ``green`` (all others red)."""

    name: str
    green: frozenset[int]

    def state(self, n_links: int) -> str:
        """The SUMO signal state string of this phase."""
        return "".join(GREEN if i in self.green else RED for i in range(n_links))


def transition_state(old: Phase, new: Phase, n_links: int) -> str:
    """Yellow between two greens: yellow on links green in ``old`` but not in ``new``; links green in
    both stay green; all others red."""
    chars = []
    for i in range(n_links):
        if i in old.green:
            chars.append(GREEN if i in new.green else YELLOW)
        else:
            chars.append(RED)
    return "".join(chars)


# The paper's 8 phases (Fig. 2): the standard dual-ring pairs of non-conflicting movements.
# Each entry: name -> the (approach, turn) movements that are green. Right turns move with their
# approach's through movement (they share lane 0 with it).
PAPER_PHASES: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("NS_through", (("N", THROUGH), ("N", RIGHT), ("S", THROUGH), ("S", RIGHT))),
    ("EW_through", (("E", THROUGH), ("E", RIGHT), ("W", THROUGH), ("W", RIGHT))),
    ("NS_left", (("N", LEFT), ("S", LEFT))),
    ("EW_left", (("E", LEFT), ("W", LEFT))),
    ("N_all", (("N", THROUGH), ("N", RIGHT), ("N", LEFT))),
    ("S_all", (("S", THROUGH), ("S", RIGHT), ("S", LEFT))),
    ("E_all", (("E", THROUGH), ("E", RIGHT), ("E", LEFT))),
    ("W_all", (("W", THROUGH), ("W", RIGHT), ("W", LEFT))),
)


class PhaseLayoutError(ValueError):
    """A junction does not have the movements a phase set needs."""


def paper_phases(junction: SignalJunction) -> tuple[Phase, ...]:
    """The 8 phases of the paper for a four-arm junction with through, left and right movements on
    every approach; raises :class:`PhaseLayoutError` naming the junction otherwise."""
    movements: dict[tuple[str, str], set[int]] = {}
    for link in junction.links:
        movements.setdefault((link.approach, link.turn), set()).add(link.index)
    phases = []
    for name, wanted in PAPER_PHASES:
        missing = [m for m in wanted if m not in movements]
        if missing:
            raise PhaseLayoutError(
                f"junction {junction.id!r} has no {missing} movement(s) needed by phase {name!r}; "
                "the paper's 8 phases need four arms (N, E, S, W) each with through, left and right"
            )
        phases.append(Phase(name, frozenset().union(*(movements[m] for m in wanted))))
    return tuple(phases)


def conflicts(phase: Phase, junction: SignalJunction) -> list[tuple[int, int]]:
    """Pairs of links that are green together in ``phase`` but conflict in the network."""
    green = sorted(phase.green)
    return [(i, j) for i in green for j in green if i < j and j in junction.foes[i]]


class PhaseMachine:
    """The signal of one junction under the paper's action rule.

    Args:
        phases: the selectable green phases (the action set).
        n_links: length of the signal state string.
        initial: index of the phase shown at the start.

    Time in phase counts seconds since the current green began (yellow excluded).
    """

    def __init__(self, phases: tuple[Phase, ...], n_links: int, initial: int = 0) -> None:
        self.phases = phases
        self.n_links = n_links
        self._green_states = tuple(p.state(n_links) for p in phases)
        self._yellow_states = {
            (a, b): transition_state(phases[a], phases[b], n_links)
            for a in range(len(phases))
            for b in range(len(phases))
            if a != b
        }
        self.current = initial
        self.time_in_phase = 0.0

    def reset(self, initial: int = 0) -> str:
        """Back to ``initial``; returns its green state."""
        self.current = initial
        self.time_in_phase = 0.0
        return self._green_states[initial]

    def yellow(self, action: int) -> str | None:
        """The yellow state to show before switching to ``action``; None when ``action`` extends."""
        if action == self.current:
            return None
        return self._yellow_states[(self.current, action)]

    def switch(self, action: int) -> str:
        """Make ``action`` current (after any yellow); returns its green state."""
        if action != self.current:
            self.current = action
            self.time_in_phase = 0.0
        return self._green_states[action]

    def tick(self, seconds: float) -> None:
        """Count ``seconds`` of green for the current phase."""
        self.time_in_phase += seconds

    @property
    def green_state(self) -> str:
        return self._green_states[self.current]
