"""Where vehicles wait to enter the network during one evaluation run of a controller.

    .venv/bin/python experiments/entry_backlog.py --net ../shared/scenarios/ingolstadt7/ingolstadt7.sumocfg \
        --controller dqn --checkpoint results/g95_i7/ingolstadt7/models/s0/model.pt \
        --preset experiments/ablation_cities/resco_city_release_gamma95.toml --seed 100003

A vehicle whose departure lane has no room waits outside the network (SUMO's insertion
backlog); the delay metric counts that wait as departure delay, but no lane count sees it. At
every decision step this reads every waiting vehicle's departure edge, and prints, for the
edges with the most backlog, the mean number of vehicles waiting there per decision step and
whether the edge holds one of the agents' lanes (:attr:`marl_tsc.state.AgentLayout.edges`:
what observation ``queue_moving_backlog_phase`` sums). Then the run's delay split into time
loss and departure delay, each over every scheduled vehicle (s/veh). Not ``delay`` minus the
``time_loss`` metric: that metric averages the arrived vehicles only, so the difference also
holds the time lost by vehicles still driving at the end, which is large where a run stalls.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from marl_tsc.evaluation import evaluation_run
from marl_tsc.presets import load_preset
from marl_tsc.tables import markdown_table


def backlog_by_edge(
    net: str, controller: str, settings: dict, env_options: dict, seed: int
) -> tuple[Counter, int, dict, tuple[str, ...]]:
    """Vehicles waiting to be inserted, summed over the decision steps of one run, by departure
    edge; the number of decision steps; the run's trip totals at its end
    (:meth:`marl_tsc.sim.Simulation.trip_totals`); the edges of the agents' lanes."""
    env, policy = evaluation_run(net, controller, settings, env_options, seed)
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    waiting, steps = Counter(), 0
    try:
        while env.agents:
            observations, _, _, _, infos = env.step(policy.act(observations, infos))
            if env.agents:
                api, steps = env.simulation.api, steps + 1
                waiting.update(api.vehicle.getRoute(v)[0] for v in api.simulation.getPendingVehicles())
    finally:
        env.close()
    return waiting, steps, env.last_trip_totals, env.layout.edges


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", required=True)
    parser.add_argument("--controller", default="dqn", help="a controller name (default: dqn)")
    parser.add_argument("--checkpoint", help="the model, for --controller dqn")
    parser.add_argument("--preset", help="the env options evaluation gives (a preset's [env])")
    parser.add_argument("--seed", type=int, default=100000, help="SUMO seed (default: evaluation 100000)")
    parser.add_argument("--top", type=int, default=10, help="edges to list (default: 10)")
    args = parser.parse_args(argv)
    if args.controller == "dqn" and not args.checkpoint:
        parser.error("--controller dqn needs --checkpoint")
    settings = {"checkpoint": args.checkpoint} if args.checkpoint else {}
    env_options = load_preset(args.preset).env if args.preset else {}
    waiting, steps, totals, watched = backlog_by_edge(
        args.net, args.controller, settings, env_options, args.seed
    )
    header = ("edge", "vehicles waiting, mean per decision", "an agent's lane")
    rows = [
        (edge, f"{total / max(steps, 1):.2f}", "yes" if edge in watched else "no")
        for edge, total in waiting.most_common(args.top)
    ]
    print(markdown_table(header, rows) if rows else "no vehicle waited to be inserted")
    vehicles = max(1, totals["vehicles"])
    delay, departure = totals["delay"] / vehicles, totals["depart_delay"] / vehicles
    print(
        f"delay {delay:.1f} s/veh = time loss {delay - departure:.1f} + departure delay {departure:.1f}"
        f" (over {totals['vehicles']:.0f} scheduled vehicles: arrived, driving or never inserted)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
