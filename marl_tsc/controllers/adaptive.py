"""SUMO's adaptive signal programs, the paper's two adaptive benchmarks (IV-D).

Both cycle through the phases of :func:`~marl_tsc.controllers.programs.cycle_phases` (the
paper's dual ring on its layout, the junction's own green phases elsewhere), written as a SUMO
program by :func:`~marl_tsc.controllers.programs.write_program`:

- :class:`Actuated` (gap-based): SUMO ``type="actuated"``; a green is extended while vehicles keep
  arriving with time gaps <= ``max_gap`` = 5 s at SUMO's induction loops, between ``min_green``
  and ``max_green``.
- :class:`DelayBased` (time-loss-based): SUMO ``type="delay_based"``; a green is extended while a
  vehicle within ``detector_range`` has accumulated time loss > ``min_time_loss`` = 1 s, between
  ``min_green`` and ``max_green``.
"""

from __future__ import annotations

from typing import Any

from marl_tsc.controllers.base import ControllerError, HoldController
from marl_tsc.controllers.programs import (
    PROGRAM_ID,
    RINGS,
    cycle_phases,
    env_yellow,
    programmable,
    write_program,
)
from marl_tsc.scenario import Scenario
from marl_tsc.topology import Network


class _Adaptive(HoldController):
    kind = ""

    def __init__(
        self, yellow: int | None = None, min_green: float = 5.0, max_green: float = 60.0, ring: str = "paired"
    ) -> None:
        if ring not in RINGS:
            raise ControllerError(f"{self.name}: unknown ring {ring!r}; expected one of {list(RINGS)}")
        self.ring = ring
        if not 0 < min_green <= max_green:
            raise ControllerError(
                f"{self.name}: need 0 < min_green <= max_green, got {min_green}, {max_green}"
            )
        self.yellow = yellow
        self.min_green = min_green
        self.max_green = max_green

    def params(self) -> dict[str, str]:
        raise NotImplementedError

    def env_options(self, scenario: Scenario, network: Network, options: dict[str, Any]) -> dict[str, Any]:
        del scenario
        timing = (self.min_green, self.min_green, self.max_green)
        lights = programmable(network, self.ring)
        greens = {tls: [timing] * len(cycle_phases(network.junctions[tls], self.ring)) for tls in lights}
        yellow = env_yellow(self.yellow, options)
        path = write_program(network, self.kind, greens, yellow, self.params(), ring=self.ring)
        return {"sumo_program": PROGRAM_ID, "additional_files": (str(path),)}


class Actuated(_Adaptive):
    """Gap-based actuated control (SUMO ``type="actuated"``).

    Args:
        max_gap: a green is extended while successive vehicles pass the loop within this many
            seconds (paper: 5 s).
        detector_gap: loop distance from the stop line, in seconds of travel at the speed limit.
        passing_time: seconds a vehicle needs from the loop to the stop line (SUMO's default).
        yellow, min_green, max_green: seconds (yellow None: the env's).
        ring: the phase sequence on the paper's layout (:data:`RINGS`).
    """

    name = "actuated"
    kind = "actuated"

    def __init__(
        self,
        max_gap: float = 5.0,
        detector_gap: float = 2.0,
        passing_time: float = 1.9,
        yellow: int | None = None,
        min_green: float = 5.0,
        max_green: float = 60.0,
        ring: str = "paired",
    ) -> None:
        super().__init__(yellow, min_green, max_green, ring)
        self.max_gap, self.detector_gap, self.passing_time = max_gap, detector_gap, passing_time

    def params(self) -> dict[str, str]:
        return {
            "max-gap": f"{self.max_gap:g}",
            "detector-gap": f"{self.detector_gap:g}",
            "passing-time": f"{self.passing_time:g}",
        }


class DelayBased(_Adaptive):
    """Time-loss-based control (SUMO ``type="delay_based"``).

    Args:
        min_time_loss: a green is extended while an approaching vehicle has accumulated more
            than this many seconds of time loss (paper: 1 s). SUMO reads the key ``minTimeloss``.
        detector_range: metres upstream of the stop line that are watched.
        yellow, min_green, max_green: seconds (yellow None: the env's).
        ring: the phase sequence on the paper's layout (:data:`RINGS`).
    """

    name = "delay_based"
    kind = "delay_based"

    def __init__(
        self,
        min_time_loss: float = 1.0,
        detector_range: float = 100.0,
        yellow: int | None = None,
        min_green: float = 5.0,
        max_green: float = 60.0,
        ring: str = "paired",
    ) -> None:
        super().__init__(yellow, min_green, max_green, ring)
        self.min_time_loss, self.detector_range = min_time_loss, detector_range

    def params(self) -> dict[str, str]:
        return {"minTimeloss": f"{self.min_time_loss:g}", "detectorRange": f"{self.detector_range:g}"}
