"""Benchmark protocols: what a protocol fixes, its baselines, and the numbers it publishes.

A protocol names the preset that fixes its env (:data:`PROTOCOLS`); a learner's preset may change
anything but :data:`PROTOCOL_OPTIONS`. Each map runs at its own decision step and yellow where
the protocol's table names it (:data:`RESCO_TIMING`, :func:`map_timing`); a map the table does
not list gets the protocol preset's. :data:`RESCO_PUBLISHED` holds RESCO's own delays (s/veh)
for the maps that it reports, printed beside ours."""

from __future__ import annotations

PROTOCOLS = {"resco": "resco"}
"""Protocol name -> the preset that fixes its env, learner and training budget."""

BASELINES = ("max_pressure", "max_wave", "fixed", "actuated", "lqf", "delay_based")
PROTOCOL_OPTIONS = ("delta", "yellow", "timing", "time_to_teleport", "horizon", "phases")
"""Env options a protocol fixes: a learner's preset may change anything else."""
REFERENCE = "max_pressure"
LEARNER = "dqn"

RESCO_TIMING: dict[str, tuple[int, int]] = {
    "grid4x4": (10, 3),
    "arterial4x4": (5, 2),
    "arterial5x5": (5, 2),
    "ingolstadt1": (10, 3),
    "ingolstadt7": (10, 3),
    "ingolstadt21": (10, 3),
    "cologne1": (10, 3),
    "cologne3": (10, 3),
    "cologne8": (10, 3),
    "turin5": (10, 3),
}
"""RESCO's map -> (``step_length``, ``yellow_length``) in seconds, read from its repository
(Pi-Star-Lab/RESCO at fc65e91, ``resco_benchmark/config/map_config.py``)."""
TIMING = {"resco": RESCO_TIMING}
"""Protocol name -> its per-map table of (decision step, yellow), seconds."""


def map_timing(protocol: str, scenario: str, default: tuple[int, int]) -> dict[str, int]:
    """The env's ``delta`` and ``yellow`` (s) for ``scenario`` (a scenario's name: a
    ``.sumocfg``'s stem) under ``protocol``: its table's entry, else ``default`` (the protocol
    preset's)."""
    delta, yellow = TIMING.get(protocol, {}).get(scenario, default)
    return {"delta": delta, "yellow": yellow}


RESCO_PUBLISHED: dict[str, dict[str, float]] = {
    "grid4x4": {
        "IDQN": 32.9,
        "IPPO": 44.0,
        "MPLight": 46.9,
        "FMA2C": 99.8,
        "MAXPRESSURE": 50.7,
        "MAXWAVE": 33.3,
    },
    "arterial4x4": {
        "IDQN": 1168.3,
        "IPPO": 686.6,
        "MPLight": 837.8,
        "FMA2C": 654.1,
        "MAXPRESSURE": 825.6,
        "MAXWAVE": 678.4,
    },
    "cologne1": {
        "IDQN": 26.1,
        "IPPO": 43.2,
        "MPLight": 28.7,
        "FMA2C": 30.8,
        "MAXPRESSURE": 27.6,
        "MAXWAVE": 25.8,
        "FIXED": 54.6,
    },
    "cologne3": {
        "IDQN": 24.0,
        "IPPO": 24.0,
        "MPLight": 83.6,
        "FMA2C": 26.9,
        "MAXPRESSURE": 23.5,
        "MAXWAVE": 19.4,
        "FIXED": 37.6,
    },
    "cologne8": {
        "IDQN": 22.1,
        "IPPO": 21.6,
        "MPLight": 60.4,
        "FMA2C": 33.9,
        "MAXPRESSURE": 28.1,
        "MAXWAVE": 20.9,
        "FIXED": 58.0,
    },
    "ingolstadt1": {
        "IDQN": 21.5,
        "IPPO": 20.9,
        "MPLightFULL": 28.3,
        "FMA2C": 27.0,
        "MAXPRESSURE": 22.6,
        "MAXWAVE": 25.6,
        "FIXED": 38.1,
    },
    "ingolstadt7": {
        "IDQN": 31.2,
        "IPPO": 31.7,
        "MPLight": 48.2,
        "FMA2C": 51.4,
        "MAXPRESSURE": 39.3,
        "MAXWAVE": 65.6,
        "FIXED": 87.0,
    },
    "ingolstadt21": {
        "IDQN": 59.6,
        "IPPO": 93.1,
        "MPLight": 78.2,
        "FMA2C": 90.3,
        "MAXPRESSURE": 97.9,
        "MAXWAVE": 65.4,
        "FIXED": 118.4,
    },
}
"""RESCO's delays (s/veh), from its repository (Pi-Star-Lab/RESCO at fc65e91,
``resco_benchmark/utils/avg_timeLoss.py``): for each algorithm the lowest over training
episodes of the per-episode delay averaged over trials, RESCO's way of reporting; for FIXED and
MAXPRESSURE (no training) the lowest of their episodes. MAXWAVE is RESCO's greedy baseline,
``max_wave`` here; ingolstadt1 has MPLightFULL only. cologne8, ingolstadt1 and ingolstadt21
are read from the same repository's ``resco_benchmark/environments/`` (sumo-rl's copies differ:
two ingolstadt21 phases commented out, vehicle colours). grid4x4 and arterial4x4 ran at their own
timing (:data:`RESCO_TIMING`: arterial4x4 at 5-s steps with a 2-s yellow)."""
