"""Controllers: one interface (:class:`~marl_tsc.controllers.base.Controller`) for every policy.

| name           | what                                                        | who runs the lights |
|----------------|-------------------------------------------------------------|---------------------|
| ``fixed``      | Webster cycle, greens proportional to demand (paper IV-D);  | SUMO static program |
|                | the network's own program on other layouts (city networks)  |                     |
| ``green_wave`` | fixed-time, common cycle, offsets for an E-W green wave     | SUMO static program |
| ``actuated``   | gap-based, max-gap 5 s (paper IV-D)                         | SUMO actuated       |
| ``delay_based``| time-loss-based, minTimeloss 1 s (paper IV-D)               | SUMO delay_based    |
| ``max_pressure``| Varaiya's max-pressure over each junction's phases         | the env             |
| ``max_wave``   | the phase serving the most vehicles near the stop line      | the env             |
| ``lqf``        | longest-queue-first over each junction's phases             | the env             |
| ``random``     | uniformly random phase                                      | the env             |
| ``dqn``        | a trained Q-network, greedy (option ``checkpoint``)         | the env             |
"""

from __future__ import annotations

import inspect
from typing import Any

from marl_tsc.controllers.adaptive import Actuated, DelayBased
from marl_tsc.controllers.base import Controller, ControllerError
from marl_tsc.controllers.learned import DQNController
from marl_tsc.controllers.programs import FixedTime, GreenWave
from marl_tsc.controllers.rules import LongestQueueFirst, MaxPressure, MaxWave, RandomController

CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        FixedTime,
        GreenWave,
        Actuated,
        DelayBased,
        MaxPressure,
        MaxWave,
        LongestQueueFirst,
        RandomController,
        DQNController,
    )
}
BASELINES = tuple(name for name in CONTROLLERS if name != "dqn")


def make_controller(name: str, **options: Any) -> Controller:
    """A controller by registry name with its options (e.g. ``max_green=45``); ControllerError
    listing the valid names or options otherwise. A label that is not a registry name may stand
    for one given as the option ``controller``: ``make_controller("rl_P1", controller="dqn",
    checkpoint=...)``."""
    if name not in CONTROLLERS and "controller" in options:
        name = options.pop("controller")
    options.pop("controller", None)
    if name not in CONTROLLERS:
        raise ControllerError(f"unknown controller {name!r}; expected one of {list(CONTROLLERS)}")
    cls = CONTROLLERS[name]
    accepted = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ControllerError(f"controller {name!r} has no option(s) {unknown}; its options are {accepted}")
    return cls(**options)


__all__ = ["BASELINES", "CONTROLLERS", "Controller", "ControllerError", "DQNController", "make_controller"]
