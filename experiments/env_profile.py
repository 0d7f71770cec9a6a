"""Where the env's wall time goes, per part: the profile behind the overhead tables of
docs/BENCHMARKS.md.

    python -m experiments.env_profile --nets single grid3x3 grid10x10 cologne3 --delta 5 --episodes 3
    python -m experiments.env_profile --nets grid32x32 --lights random --timing fixed_step --horizon 300

Each network runs ``--episodes`` episodes of ``horizon`` seconds in one process, timed with
``time.perf_counter`` around each part; the first episode warms up and is not counted.
``--lights network`` (default): the network's own programs (``sumo_program="network"``: the
traffic does not depend on the actions) and a fixed valid action per agent; ``random``: the
env sets the lights, uniformly random valid actions (seeded), the same in every episode.
Parts, in microseconds per env step (one decision of every agent) and as a share of the episode's wall time:

- ``SUMO step``: inside ``simulationStep`` (``env.sumo_seconds``);
- ``per-second reads``: the rest of :meth:`marl_tsc.sim.Simulation.advance` (the halting
  vehicles on the queue edges and the simulation's counts, every second, and the loop);
- ``lane reads``: :meth:`~marl_tsc.sim.Simulation.read_lanes` (two getters per watched lane);
- ``signal states``: :meth:`~marl_tsc.sim.Simulation.set_signal_state` (``--lights random``);
- ``state``, ``observation``, ``reward``, ``action checks``, ``infos``: the env's methods;
- ``rest``: everything else inside ``step`` (phase machines, the deadlock check, dicts).

The timers cost about 0.3 us per call (8 calls a step, and one per signal state set). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from experiments.timers import timed

PARTS = (
    "SUMO step",
    "per-second reads",
    "lane reads",
    "signal states",
    "state",
    "observation",
    "reward",
    "action checks",
    "infos",
)


def profile(net: str, delta: int, horizon: int, episodes: int, lights: str, timing: str) -> dict[str, float]:
    """Seconds per part over ``episodes - 1`` episodes, with ``steps`` and ``wall``."""
    import numpy as np

    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.scenario import is_named
    from marl_tsc.sim import Simulation

    demand = "P1" if is_named(net) else None
    options = {"sumo_program": "network"} if lights == "network" else {}
    env = TrafficSignalEnv(net=net, demand=demand, horizon=horizon, delta=delta, timing=timing, **options)
    spent: Counter[str] = Counter()

    Simulation.advance = timed(spent, "advance", Simulation.advance)
    Simulation.read_lanes = timed(spent, "lane reads", Simulation.read_lanes)
    Simulation.set_signal_state = timed(spent, "signal states", Simulation.set_signal_state)
    env._snapshot = timed(spent, "state", env._snapshot)
    env._observe = timed(spent, "observation", env._observe)
    env._reward = timed(spent, "reward", env._reward)
    env._validate = timed(spent, "action checks", env._validate)
    env._infos = timed(spent, "infos", env._infos)
    totals: Counter[str] = Counter(dict.fromkeys(PARTS, 0.0))  # a part never called costs 0
    for episode in range(episodes):
        _, infos = env.reset(seed=0)
        valid = [np.flatnonzero(infos[a]["action_mask"]).tolist() for a in env.agents]
        rng = np.random.default_rng(0)
        draw = [len(v) for v in valid] if lights == "random" else [1] * len(valid)
        spent.clear()  # what reset spent is not part of the steps
        steps, started = 0, time.perf_counter()
        while env.agents:
            picks = rng.integers(0, draw).tolist()
            env.step({a: v[k] for a, v, k in zip(env.agents, valid, picks, strict=True)})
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
    parser.add_argument("--lights", choices=("network", "random"), default="network")
    parser.add_argument("--timing", default="paper", help="env timing: paper or fixed_step")
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error("--episodes must be at least 2 (the first warms up)")
    header = "| part | " + " | ".join(args.nets) + " |"
    rows = {part: [] for part in (*PARTS, "rest", "env / its own SUMO step")}
    for net in args.nets:
        t = profile(net, args.delta, args.horizon, args.episodes, args.lights, args.timing)
        rest = t["wall"] - sum(t[p] for p in PARTS)
        for part in PARTS:
            rows[part].append(f"{t[part] / t['steps'] * 1e6:.0f} us ({t[part] / t['wall']:.0%})")
        rows["rest"].append(f"{rest / t['steps'] * 1e6:.0f} us ({rest / t['wall']:.0%})")
        rows["env / its own SUMO step"].append(f"{t['wall'] / t['SUMO step']:.2f} ({t['agents']} agents)")
    print(header)
    print("|---|" + "---|" * len(args.nets))
    for part, cells in rows.items():
        print(f"| {part} | " + " | ".join(cells) + " |")
    print(
        f"\nPer env step (every agent decides once, every {args.delta} s); share of the env's wall time; "
        f"lights {args.lights}, timing {args.timing}."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
