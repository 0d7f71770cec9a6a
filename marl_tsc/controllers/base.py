"""The one controller interface shared by every policy, baseline or learned.

The evaluation (:func:`marl_tsc.evaluation.plan`) and the episode loop
(:func:`marl_tsc.episode.run_episode`) do, for every controller::

    options |= controller.env_options(scenario, network, options)
    env = TrafficSignalEnv(..., **options)
    controller.check(env)
    observations, infos = env.reset(seed=seed)
    controller.reset(env, seed)
    while env.agents:
        observations, ... = env.step(controller.act(observations, infos))

Controllers that hand the lights to SUMO's own programs (fixed-time, actuated, delay_based) return
``sumo_program`` / ``additional_files`` from :meth:`Controller.env_options`; the env then ignores
their actions, and every controller is still measured by the same loop and metrics.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from marl_tsc.scenario import Scenario
from marl_tsc.topology import Network


class ControllerError(ValueError):
    """A controller cannot run on this network or configuration; the message says why."""


class Controller:
    """Base class. Subclasses override what they need.

    Attributes:
        name: registry name, used in result tables.
    """

    name = "controller"

    def env_options(self, scenario: Scenario, network: Network, options: dict[str, Any]) -> dict[str, Any]:
        """Env options this controller needs on top of ``options`` (the env options it will run
        under, as given), e.g. a SUMO program to load, timed for the scenario's routes and the
        env's yellow and horizon. Default: none."""
        del scenario, network, options
        return {}

    def check(self, env: Any) -> None:
        """Raise :class:`ControllerError` before any run if the controller cannot drive ``env``."""
        del env

    def reset(self, env: Any, seed: int) -> None:
        """Called after ``env.reset(seed=seed)``; keep ``env`` to read traffic state."""
        self.env = env
        self.rng = np.random.default_rng(seed)

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, int]:
        """One action per live agent."""
        raise NotImplementedError


class HoldController(Controller):
    """For SUMO-run programs: the env ignores actions, so send phase 0 for every agent."""

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, int]:
        return dict.fromkeys(observations, 0)
