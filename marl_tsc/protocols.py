"""Benchmark protocols: what a protocol fixes, its baselines, and the numbers it publishes.

A protocol names the preset that fixes its env (:data:`PROTOCOLS`); a learner's preset may change
anything but :data:`PROTOCOL_OPTIONS`. :data:`RESCO_PUBLISHED` holds RESCO's own delays (s/veh)
for the maps that it reports, printed beside ours."""

from __future__ import annotations

PROTOCOLS = {"resco": "resco"}
"""Protocol name -> the preset that fixes its env, learner and training budget."""

BASELINES = ("max_pressure", "fixed", "actuated", "lqf", "delay_based")
PROTOCOL_OPTIONS = ("delta", "yellow", "timing", "time_to_teleport", "horizon", "phases")
"""Env options a protocol fixes: a learner's preset may change anything else."""
REFERENCE = "max_pressure"
LEARNER = "dqn"

RESCO_PUBLISHED: dict[str, dict[str, float]] = {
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
MAXPRESSURE (no training) the lowest of their episodes. MAXWAVE is a baseline of RESCO's that
marl_tsc does not run; ingolstadt1 has MPLightFULL only. cologne8, ingolstadt1 and ingolstadt21
are read from the same repository's ``resco_benchmark/environments/`` (sumo-rl's copies differ:
two ingolstadt21 phases commented out, vehicle colours)."""
