"""The one episode loop: env + controller + seed -> the episode's metrics.

Evaluation (:mod:`marl_tsc.evaluation`), validation during training and ``watch`` all run
episodes through :func:`run_episode`, so every controller, baseline or learned, is measured by
the same code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from marl_tsc.controllers.base import Controller

OnStep = Callable[[Any, dict[str, dict]], None]
"""``on_step(env, infos)``, called after every decision step (e.g. to record a frame)."""


def run_episode(
    env: Any, controller: Controller, seed: int, on_step: OnStep | None = None
) -> dict[str, float]:
    """Run one episode of ``env`` (SUMO seed ``seed``) under ``controller``; returns the
    episode metrics of :mod:`marl_tsc.metrics` (what every agent's info holds at the end)."""
    controller.check(env)
    observations, infos = env.reset(seed=seed)
    controller.reset(env, seed)
    while env.agents:
        observations, _, _, _, infos = env.step(controller.act(observations, infos))
        if on_step is not None:
            on_step(env, infos)
    return next(iter(infos.values()))["metrics"]
