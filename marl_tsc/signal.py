"""Signal phases and the phase machine: pure Python, no simulator.

A :class:`Phase` is a set of controlled links shown green. Two ways to get a junction's action set:

- :func:`paper_phases`: the paper's 8 phases (Fig. 2), built from a four-arm junction's movements;
- :func:`program_phases`: the green phases of the junction's own SUMO program (any network): every
  distinct phase state that shows some green (``G`` or ``g``) and no yellow, in program order.
  All-red and yellow phases are dropped; partial phases (some links green, the rest red) are
  greens like any other. Permissive greens (``g``) stay permissive. Signal indices that no
  connection uses are shown red.

:func:`junction_phases` chooses between them (``"auto"``: the paper's phases on junctions with the
paper's approach layout, :func:`is_paper_layout`; the program's everywhere else).

:class:`PhaseMachine` applies the paper's action rule (section III-B): choosing the current phase
extends it by delta seconds; choosing another phase first shows yellow, for ``yellow`` seconds, on
exactly the links that lose green, then the new phase. The yellow is derived per pair of greens,
so it is right for any program. Under the env's fixed-step timing a change may also show a red
clearance after the yellow (:meth:`PhaseMachine.clearance`), as long as the junction's program
has an all-red phase (:func:`all_red_seconds`).
"""

from __future__ import annotations

from dataclasses import dataclass

from marl_tsc.topology import LEFT, RIGHT, THROUGH, SignalJunction

GREEN, YELLOW, RED = "G", "y", "r"


GREENS = frozenset("Gg")
YELLOWS = frozenset("yYu")  # amber, and SUMO's red+yellow ("u")
PHASE_MODES = ("auto", "paper", "program")
NETWORK_PROGRAM = "network"  # env option sumo_program: every light runs its own program from the net


@dataclass(frozen=True)
class Phase:
    """A signal phase: ``name``, the link indices that are ``green`` (all others red) and, for a
    phase taken from a SUMO program, its exact ``signal`` state (keeps ``g`` permissive greens)."""

    name: str
    green: frozenset[int]
    signal: str | None = None

    def state(self, n_links: int) -> str:
        """The SUMO signal state string of this phase."""
        if self.signal is not None:
            return self.signal
        return "".join(GREEN if i in self.green else RED for i in range(n_links))


def transition_state(old: Phase, new: Phase, n_links: int) -> str:
    """Yellow between two greens: yellow on links green in ``old`` but not in ``new``; links green in
    both keep their green (``G`` or ``g``); all others red."""
    shown = old.state(n_links)
    chars = []
    for i in range(n_links):
        if i in old.green:
            chars.append(shown[i] if i in new.green else YELLOW)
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


def program_phases(junction: SignalJunction) -> tuple[Phase, ...]:
    """The green phases of the junction's own program (see the module docstring), named
    ``"program{k}"`` by their position among the greens."""
    used = junction.link_at
    # a signal index no connection uses stays red (it controls nothing)
    shown = ("".join(c if i in used else RED for i, c in enumerate(s)) for s in junction.program_states)
    states = dict.fromkeys(s for s in shown if GREENS & set(s) and not YELLOWS & set(s))
    return tuple(
        Phase(f"program{k}", frozenset(i for i, c in enumerate(s) if c in GREENS), s)
        for k, s in enumerate(states)
    )


def all_red_seconds(junction: SignalJunction) -> int:
    """Seconds of the all-red interval of the junction's own program: the longest phase whose
    state is red on every link (``r``, or ``s`` stop), rounded to whole seconds; 0 when the
    program has none."""
    reds = [
        duration
        for state, duration in zip(junction.program_states, junction.program_durations, strict=False)
        if state and set(state) <= {"r", "s"}
    ]
    return round(max(reds, default=0.0))


def is_paper_layout(junction: SignalJunction) -> bool:
    """True when the junction has the paper's approaches (Fig. 1): four arms N, E, S, W, each of
    three lanes: lane 0 through and right, lane 1 through, lane 2 left only."""
    turns: dict[str, dict[int, set[str]]] = {}
    for link in junction.links:
        lane = int(link.from_lane.rsplit("_", 1)[1])
        turns.setdefault(link.approach, {}).setdefault(lane, set()).add(link.turn)
    wanted = {0: {THROUGH, RIGHT}, 1: {THROUGH}, 2: {LEFT}}
    return sorted(turns) == sorted("NESW") and all(lanes == wanted for lanes in turns.values())


def junction_phases(junction: SignalJunction, mode: str = "auto") -> tuple[Phase, ...]:
    """The action set of ``junction``: ``"paper"`` (:func:`paper_phases`, PhaseLayoutError where
    the layout lacks them), ``"program"`` (:func:`program_phases`) or ``"auto"`` (paper on the
    paper's layout, :func:`is_paper_layout`, else program). A junction with fewer than two
    phases has no choice to make and is not an agent (the env leaves it to its own program)."""
    if mode == "paper":
        return paper_phases(junction)
    if mode == "program":
        return program_phases(junction)
    if mode != "auto":
        raise ValueError(f"unknown phase mode {mode!r}; expected one of {list(PHASE_MODES)}")
    return paper_phases(junction) if is_paper_layout(junction) else program_phases(junction)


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

    Time in phase counts seconds since the current green began (yellow excluded); ``changed``
    is True once the machine has switched to another phase (False for the initial phase, which
    no minimum green holds).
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
        self.changed = False

    def reset(self, initial: int = 0) -> str:
        """Back to ``initial``; returns its green state."""
        self.current = initial
        self.time_in_phase = 0.0
        self.changed = False
        return self._green_states[initial]

    def yellow(self, action: int) -> str | None:
        """The yellow state to show before switching to ``action``; None when ``action`` extends."""
        if action == self.current:
            return None
        return self._yellow_states[(self.current, action)]

    def clearance(self, action: int) -> str | None:
        """The red clearance after the yellow before ``action``: red on the links that lose
        green, the links green in both phases keep their green; None when ``action`` extends."""
        yellow = self.yellow(action)
        return None if yellow is None else yellow.replace(YELLOW, RED)

    def switch(self, action: int) -> str:
        """Make ``action`` current (after any yellow); returns its green state."""
        if action != self.current:
            self.current = action
            self.time_in_phase = 0.0
            self.changed = True
        return self._green_states[action]

    def tick(self, seconds: float) -> None:
        """Count ``seconds`` of green for the current phase."""
        self.time_in_phase += seconds

    @property
    def green_state(self) -> str:
        return self._green_states[self.current]
