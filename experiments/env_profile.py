"""Where the env's wall time goes, per part, on the same traffic: the profile behind the overhead
table of docs/BENCHMARKS.md.

    python -m experiments.env_profile --nets single grid3x3 grid10x10 cologne3 --delta 5 --episodes 3

Each network runs ``--episodes`` episodes of ``horizon`` seconds in one process with the
network's own programs (``sumo_program="network"``: the traffic does not depend on the actions)
and a fixed valid action per agent, timed with ``time.perf_counter`` around each part; the first
episode warms up and is not counted. Parts, in microseconds per env step (one decision of every
agent) and as a share of the episode's wall time:

- ``SUMO step``: inside ``simulationStep`` (``env.sumo_seconds``);
- ``per-second reads``: the rest of :meth:`marl_tsc.sim.Simulation.advance` (the halting
  vehicles on the queue edges and the simulation's counts, every second, and the loop);
- ``lane reads``: :meth:`~marl_tsc.sim.Simulation.read_lanes` (two getters per watched lane);
- ``state``, ``observation``, ``reward``, ``action checks``, ``infos``: the env's methods;
- ``rest``: everything else inside ``step`` (signal state changes, phase machines, dicts).

The timers cost about 0.3 us per call (8 calls a step). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

PARTS = (
    "SUMO step",
    "per-second reads",
    "lane reads",
    "state",
    "observation",
    "reward",
    "action checks",
    "infos",
)


def profile(net: str, delta: int, horizon: int, episodes: int) -> dict[str, float]:
    """Seconds per part over ``episodes - 1`` episodes, with ``steps`` and ``wall``."""
    import numpy as np

    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.scenario import is_named
    from marl_tsc.sim import Simulation

    demand = "P1" if is_named(net) else None
    env = TrafficSignalEnv(net=net, demand=demand, horizon=horizon, delta=delta, sumo_program="network")
    spent: Counter[str] = Counter()

    def timed(part: str, fn):
        def wrapper(*args, **kwargs):
            started = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[part] += time.perf_counter() - started

        return wrapper

    Simulation.advance = timed("advance", Simulation.advance)
    Simulation.read_lanes = timed("lane reads", Simulation.read_lanes)
    env._snapshot = timed("state", env._snapshot)
    env._observe = timed("observation", env._observe)
    env._reward = timed("reward", env._reward)
    env._validate = timed("action checks", env._validate)
    env._infos = timed("infos", env._infos)
    totals: Counter[str] = Counter()
    for episode in range(episodes):
        _, infos = env.reset(seed=0)
        actions = {a: int(np.flatnonzero(infos[a]["action_mask"])[0]) for a in env.agents}
        spent.clear()  # what reset spent is not part of the steps
        steps, started = 0, time.perf_counter()
        while env.agents:
            env.step(actions)
            steps += 1
        wall = time.perf_counter() - started
        if episode == 0:
            continue  # warm-up
        sumo = env.sumo_seconds
        totals.update(spent)
        totals["SUMO step"] += sumo
        totals["per-second reads"] += spent["advance"] - sumo
        totals["wall"] += wall
        totals["steps"] += steps
        totals["agents"] = len(env.possible_agents)
    del totals["advance"]
    return dict(totals)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--nets", nargs="+", default=["single", "grid3x3", "grid10x10"])
    parser.add_argument("--delta", type=int, default=5, help="decision interval, s")
    parser.add_argument("--horizon", type=int, default=1800, help="seconds per episode")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per network, the first a warm-up")
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error("--episodes must be at least 2 (the first warms up)")
    header = "| part | " + " | ".join(args.nets) + " |"
    rows = {part: [] for part in (*PARTS, "rest", "env / its own SUMO step")}
    for net in args.nets:
        t = profile(net, args.delta, args.horizon, args.episodes)
        rest = t["wall"] - sum(t[p] for p in PARTS)
        for part in PARTS:
            rows[part].append(f"{t[part] / t['steps'] * 1e6:.0f} us ({t[part] / t['wall']:.0%})")
        rows["rest"].append(f"{rest / t['steps'] * 1e6:.0f} us ({rest / t['wall']:.0%})")
        rows["env / its own SUMO step"].append(f"{t['wall'] / t['SUMO step']:.2f} ({t['agents']} agents)")
    print(header)
    print("|---|" + "---|" * len(args.nets))
    for part, cells in rows.items():
        print(f"| {part} | " + " | ".join(cells) + " |")
    print(f"\nPer env step (every agent decides once, every {args.delta} s); share of the env's wall time.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
