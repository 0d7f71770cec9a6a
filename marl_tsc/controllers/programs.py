"""Controllers that hand the lights to SUMO's own signal programs: the paper's three benchmarks.

On junctions with the paper's layout all three cycle through the same four phases, the usual
dual-ring sequence with leading protected lefts, each followed by ``yellow`` seconds of yellow on
the links that lose green:

    NS_left -> NS_through -> EW_left -> EW_through -> (repeat)

(the single-approach phases of the action set are not used: with opposing demands of the same
order, the paired phases serve two approaches at once.) On any other junction (T-junctions, city
networks) they cycle through the green phases of the junction's own program, in program order
(:func:`cycle_phases`).

- :class:`FixedTime`: on networks whose junctions all have the paper's layout, green splits
  pre-calculated from the demand (paper IV-D): Webster's cycle
  ``C = (1.5 L + 5) / (1 - Y)`` clipped to ``cycle_bounds``, with lost time ``L`` = 4 x yellow
  and ``Y`` the sum of the phases' critical flow ratios (critical lane flow / saturation flow of
  0.5 veh/s/lane = 1800 veh/h); the effective green ``C - L`` is split in proportion to the
  flow ratios, no green shorter than ``min_green``. On any other network: the network's own
  programs, as their authors timed them (a city scenario's plans; netconvert's defaults on a
  generated network with T-junctions).
- The two adaptive programs, :class:`~marl_tsc.controllers.adaptive.Actuated` and
  :class:`~marl_tsc.controllers.adaptive.DelayBased`, are in :mod:`marl_tsc.controllers.adaptive`;
  they use this module's program writer.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from marl_tsc.controllers.base import ControllerError, HoldController
from marl_tsc.env import DEFAULT_HORIZON, EnvOptions, episode_length
from marl_tsc.files import atomic_write
from marl_tsc.routes import demand_changes, link_rates
from marl_tsc.scenario import Scenario
from marl_tsc.signal import (
    NETWORK_PROGRAM,
    Phase,
    PhaseLayoutError,
    is_paper_layout,
    paper_phases,
    program_phases,
    transition_state,
)
from marl_tsc.topology import Network, SignalJunction

RING = ("NS_left", "NS_through", "EW_left", "EW_through")
RINGS = {
    "paired": RING,  # opposing approaches together: the usual dual ring, leading lefts
    "split": ("N_all", "E_all", "S_all", "W_all"),  # one approach at a time: fits asymmetric demand
}
"""Phase sequences of the SUMO-program baselines on the paper's layout (option ``ring``)."""
SATURATION_FLOW = 0.5  # vehicles per second per lane (1800 veh/h)
PROGRAM_ID = "marl_tsc"


def _cache_dir() -> Path:
    return Path(os.environ.get("MARL_TSC_CACHE", Path.home() / ".cache" / "marl_tsc")) / "programs"


def ring_phases(junction: SignalJunction, ring: str = "paired") -> tuple[Phase, ...]:
    """The four phases of ``RINGS[ring]`` for ``junction``; ControllerError if it lacks them."""
    if ring not in RINGS:
        raise ControllerError(f"unknown ring {ring!r}; expected one of {list(RINGS)}")
    try:
        by_name = {p.name: p for p in paper_phases(junction)}
    except PhaseLayoutError as err:
        raise ControllerError(f"SUMO-program baselines need the paper's 8-phase layout: {err}") from err
    return tuple(by_name[name] for name in RINGS[ring])


def cycle_phases(junction: SignalJunction, ring: str = "paired") -> tuple[Phase, ...]:
    """The phases a SUMO-program baseline cycles through: ``RINGS[ring]`` on the paper's layout,
    the junction's own program greens elsewhere."""
    return ring_phases(junction, ring) if is_paper_layout(junction) else program_phases(junction)


def programmable(network: Network, ring: str = "paired") -> list[str]:
    """The lights a baseline program drives: those with two or more phases to cycle through (the
    env's agents under its default phases); the rest keep their own program."""
    return [tls for tls, junction in network.junctions.items() if len(cycle_phases(junction, ring)) >= 2]


def _add_logic(
    root: ET.Element,
    junction: SignalJunction,
    kind: str,
    program_id: str,
    timings: list[tuple[float, float, float]],
    yellow: int,
    params: dict[str, str],
    offset: float,
    ring: str,
) -> None:
    """One ``<tlLogic>``: the :func:`cycle_phases` of ``junction`` with ``timings`` (duration,
    minDur, maxDur in seconds), each followed by ``yellow`` seconds of yellow."""
    phases = cycle_phases(junction, ring)
    logic = ET.SubElement(
        root,
        "tlLogic",
        {"id": junction.id, "type": kind, "programID": program_id, "offset": f"{offset:g}"},
    )
    for key, value in params.items():
        ET.SubElement(logic, "param", {"key": key, "value": value})
    for k, (phase, (duration, min_dur, max_dur)) in enumerate(zip(phases, timings, strict=True)):
        attrs = {"duration": f"{duration:g}", "state": phase.state(junction.n_links)}
        if kind != "static":
            attrs |= {"minDur": f"{min_dur:g}", "maxDur": f"{max_dur:g}"}
        ET.SubElement(logic, "phase", attrs)
        if yellow > 0:
            following = phases[(k + 1) % len(phases)]
            state = transition_state(phase, following, junction.n_links)
            ET.SubElement(logic, "phase", {"duration": str(yellow), "state": state})


def _write_additional(root: ET.Element, kind: str) -> Path:
    """Write ``root`` to a cache file named by its content hash (atomically, so parallel workers
    can share it); returns the path."""
    ET.indent(root, space="    ")
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    path = _cache_dir() / f"{kind}-{hashlib.sha256(data).hexdigest()[:16]}.add.xml"
    if not path.exists():
        atomic_write(path, lambda tmp: tmp.write_bytes(data))
    return path


def write_program(
    network: Network,
    kind: str,
    greens: dict[str, list[tuple[float, float, float]]],
    yellow: int,
    params: dict[str, str],
    offsets: dict[str, float] | None = None,
    ring: str = "paired",
) -> Path:
    """Write one ``<tlLogic>`` per junction into an additional file and return its path.

    ``greens[tls]`` holds (duration, minDur, maxDur) in seconds for each phase of
    :func:`cycle_phases`. The file lives in a cache folder named by its content hash and is
    written atomically, so parallel workers can share it. ``offsets[tls]`` (s) delays that
    light's program start.
    """
    root = ET.Element("additional")
    for tls, timings in greens.items():
        offset = (offsets or {}).get(tls, 0.0)
        _add_logic(root, network.junctions[tls], kind, PROGRAM_ID, timings, yellow, params, offset, ring)
    return _write_additional(root, kind)


def write_time_of_day_program(
    network: Network,
    periods: list[tuple[float, dict[str, list[tuple[float, float, float]]]]],
    yellow: int,
    ring: str = "paired",
) -> Path:
    """Time-of-day plans: ``periods`` holds (start s, greens per light as for
    :func:`write_program`) in time order, the first starting at the episode's begin. Period k
    is program ``marl_tsc`` (k = 0) or ``marl_tsc_{k}``; a SUMO WAUT per light switches to it
    at its start (simulation time), as a controller's time-of-day plan would."""
    root = ET.Element("additional")
    for k, (_, greens) in enumerate(periods):
        for tls, timings in greens.items():
            program = PROGRAM_ID if k == 0 else f"{PROGRAM_ID}_{k}"
            _add_logic(root, network.junctions[tls], "static", program, timings, yellow, {}, 0.0, ring)
    for tls in periods[0][1]:
        waut = ET.SubElement(root, "WAUT", {"id": f"{tls}_tod", "refTime": "0", "startProg": PROGRAM_ID})
        for k, (start, _) in enumerate(periods[1:], start=1):
            ET.SubElement(waut, "wautSwitch", {"time": f"{start:g}", "to": f"{PROGRAM_ID}_{k}"})
    for tls in periods[0][1]:
        ET.SubElement(root, "wautJunction", {"wautID": f"{tls}_tod", "junctionID": tls})
    return _write_additional(root, "static-tod")


def webster_splits(
    flow_ratios: list[float], yellow: float, min_green: float, cycle_bounds: tuple[float, float]
) -> tuple[float, list[float]]:
    """Webster's cycle and greens split in proportion to ``flow_ratios`` (critical lane flow /
    saturation flow, one per phase). Returns (cycle s, green s per phase), greens in whole
    seconds (SUMO runs 1 s steps) summing to the cycle minus the lost time."""
    n = len(flow_ratios)
    lost = n * yellow
    total = sum(flow_ratios)
    low, high = cycle_bounds
    cycle = high if total >= 0.95 else (1.5 * lost + 5.0) / (1.0 - total)
    cycle = float(round(min(max(cycle, low, lost + n * min_green), high)))
    effective = cycle - lost
    weights = list(flow_ratios) if total > 0 else [1.0] * n
    greens = [0.0] * n
    fixed: set[int] = set()
    while True:  # proportional split; phases that would fall below min_green get min_green
        free = effective - min_green * len(fixed)
        share = sum(w for i, w in enumerate(weights) if i not in fixed)
        greens = [min_green if i in fixed else free * w / share for i, w in enumerate(weights)]
        short = {i for i, g in enumerate(greens) if g < min_green and i not in fixed}
        if not short:
            break
        fixed |= short
    whole = [math.floor(g) for g in greens]  # largest-remainder rounding keeps the sum
    for i in sorted(range(n), key=lambda i: greens[i] - whole[i], reverse=True)[
        : round(effective - sum(whole))
    ]:
        whole[i] += 1
    return cycle, [float(g) for g in whole]


def _static_timings(plans: dict[str, dict[str, Any]]) -> dict[str, list[tuple[float, float, float]]]:
    """A fixed-time plan's greens as :func:`write_program`'s (duration, minDur, maxDur) per phase."""
    return {tls: [(g, g, g) for g in plan["greens"]] for tls, plan in plans.items()}


def env_yellow(yellow: int | None, options: dict[str, Any]) -> int:
    """A program's yellow seconds: its own ``yellow`` when set, else the env's (default 3)."""
    return int(yellow if yellow is not None else EnvOptions(**options).yellow)


class FixedTime(HoldController):
    """Fixed-time control: greens pre-calculated in proportion to the arrival rates (paper IV-D).

    Args:
        yellow: yellow seconds after each green; None (default): the env's ``yellow`` (paper: 3).
        min_green: shortest green, seconds.
        cycle_bounds: (shortest, longest) cycle in seconds.
        horizon: seconds of demand the rates are averaged over (P4's rates change in time; a
            fixed-time plan sees only their episode mean); None (default): the env's episode.
        ring: the phase sequence on the paper's layout (:data:`RINGS`): ``"paired"`` (default)
            or ``"split"`` (one approach at a time).
        time_of_day: False (default): one plan from the episode's mean rates. True: one plan
            per period in which the demand is constant (periods end where a route file's flow
            begins or ends, e.g. P4's 0-600, 600-1200, 1200-1800 s), switched by SUMO at the
            period's start, as practitioners run time-of-day plans.
    """

    name = "fixed"

    def __init__(
        self,
        yellow: int | None = None,
        min_green: float = 5.0,
        cycle_bounds: tuple[float, float] = (30.0, 120.0),
        horizon: float | None = None,
        ring: str = "paired",
        time_of_day: bool = False,
    ) -> None:
        if ring not in RINGS:
            raise ControllerError(f"{self.name}: unknown ring {ring!r}; expected one of {list(RINGS)}")
        if not isinstance(time_of_day, bool):
            raise ControllerError(f"{self.name}: time_of_day must be true or false, got {time_of_day!r}")
        self.ring = ring
        self.time_of_day = time_of_day
        self.yellow = yellow
        self.min_green = min_green
        self.cycle_bounds = cycle_bounds
        self.horizon = horizon

    def plan(
        self, network: Network, route_files: tuple, yellow: int = 3, horizon: float = DEFAULT_HORIZON
    ) -> dict[str, dict[str, Any]]:
        """Per junction: ``flow_ratios`` and ``greens`` (s) per :data:`RING` phase, ``cycle`` (s),
        and (for coordinated plans) the program ``offset`` (s), for an env with ``yellow`` s of
        yellow and episodes of ``horizon`` s (the controller's own values when it has them)."""
        yellow = self.yellow if self.yellow is not None else yellow
        horizon = self.horizon if self.horizon is not None else horizon
        return self._webster(network, link_rates(network, tuple(route_files), horizon), yellow)

    def _webster(
        self, network: Network, rates: dict[tuple[str, int], float], yellow: int
    ) -> dict[str, dict[str, Any]]:
        plans = {}
        for tls, junction in network.junctions.items():
            ratios = []
            for phase in ring_phases(junction, self.ring):
                lane_flow: dict[str, float] = {}
                for index in phase.green:
                    lane = junction.link_at[index].from_lane
                    lane_flow[lane] = lane_flow.get(lane, 0.0) + rates[(tls, index)]
                ratios.append(max(lane_flow.values(), default=0.0) / SATURATION_FLOW)
            cycle, greens = webster_splits(ratios, yellow, self.min_green, self.cycle_bounds)
            plans[tls] = {"flow_ratios": ratios, "greens": greens, "cycle": cycle, "yellow": yellow}
        return plans

    def env_options(self, scenario: Scenario, network: Network, options: dict[str, Any]) -> dict[str, Any]:
        if not all(is_paper_layout(j) for j in network.junctions.values()):
            return {"sumo_program": NETWORK_PROGRAM}
        yellow = env_yellow(self.yellow, options)
        if self.time_of_day:
            horizon = self.horizon if self.horizon is not None else episode_length(scenario, options)
            periods = self.period_plans(network, scenario.route_files, yellow, horizon)
            if len(periods) > 1:
                timed = [(start, _static_timings(plans)) for start, plans in periods]
                path = write_time_of_day_program(network, timed, yellow, self.ring)
                return {"sumo_program": PROGRAM_ID, "additional_files": (str(path),)}
        plans = self.plan(network, scenario.route_files, yellow, episode_length(scenario, options))
        greens = _static_timings(plans)
        offsets = {tls: plan.get("offset", 0.0) for tls, plan in plans.items()}
        path = write_program(network, "static", greens, yellow, {}, offsets, self.ring)
        return {"sumo_program": PROGRAM_ID, "additional_files": (str(path),)}

    def period_plans(
        self, network: Network, route_files: tuple, yellow: int, horizon: float
    ) -> list[tuple[float, dict[str, dict[str, Any]]]]:
        """(start s, the :meth:`plan` of the demand of [start, end)) for every period of constant
        demand in [0, horizon): the periods end where a flow begins or ends
        (:func:`marl_tsc.routes.demand_changes`)."""
        bounds = [0.0, *demand_changes(tuple(route_files), horizon), float(horizon)]
        return [
            (start, self._webster(network, link_rates(network, tuple(route_files), end, start), yellow))
            for start, end in itertools.pairwise(bounds)
        ]


class GreenWave(FixedTime):
    """Coordinated fixed-time control for arterials and grids: a green wave along the E-W road.

    Every junction runs the same cycle (the longest of their Webster cycles) with greens split in
    proportion to its own flow ratios. Junction k of a row has its EW_through green start
    ``x_k / v`` seconds after the westmost junction of that row (``x_k``: distance in metres,
    ``v``: the speed limit of the road), so eastbound vehicles driving at the limit meet greens.

    Args:
        as :class:`FixedTime`.
    """

    name = "green_wave"

    def env_options(self, scenario: Scenario, network: Network, options: dict[str, Any]) -> dict[str, Any]:
        odd = [tls for tls, j in network.junctions.items() if not is_paper_layout(j)]
        if self.ring != "paired":
            raise ControllerError("green_wave times the paired ring's EW_through; give ring='paired'")
        if self.time_of_day:
            raise ControllerError("green_wave has one coordinated plan; time_of_day is for fixed")
        if odd:
            raise ControllerError(
                f"green_wave needs the paper's junction layout everywhere; {odd} lack it (use fixed)"
            )
        return super().env_options(scenario, network, options)

    def plan(
        self, network: Network, route_files: tuple, yellow: int = 3, horizon: float = DEFAULT_HORIZON
    ) -> dict[str, dict[str, Any]]:
        plans = super().plan(network, route_files, yellow, horizon)
        cycle = max(plan["cycle"] for plan in plans.values())
        for plan in plans.values():
            _, plan["greens"] = webster_splits(
                plan["flow_ratios"], plan["yellow"], self.min_green, (cycle, cycle)
            )
            plan["cycle"] = cycle
        start = RING.index("EW_through")
        for tls, plan in plans.items():
            yellow = plan["yellow"]
            x, y, speed = _position_and_speed(network, tls)
            row = [t for t in plans if abs(_position_and_speed(network, t)[1] - y) < 1.0]
            west = min(row, key=lambda t: _position_and_speed(network, t)[0])
            begin = {t: sum(plans[t]["greens"][:start]) + start * yellow for t in (tls, west)}
            travel = (x - _position_and_speed(network, west)[0]) / speed
            plan["offset"] = float(round(begin[west] - begin[tls] + travel) % cycle)
        return plans


def _position_and_speed(network: Network, tls: str) -> tuple[float, float, float]:
    """(x, y) of a light's junction and the speed limit of its incoming lanes (m, m, m/s)."""
    junction = network.junctions[tls]
    x, y = network.nodes[tls]
    speed = max(network.lanes[lane].speed for lane in junction.incoming_lanes)
    return x, y, speed
