"""Find deadlocks: vehicles standing inside a junction whose exits are free, and rings of
standing vehicles each of which waits for the next.

    python -m experiments.junction_deadlock --net ../shared/scenarios/cologne3/cologne3.sumocfg \
        --controller dqn --checkpoint results/resco/cologne3/models/s0/model.best.pt --seed 100005

Runs one episode of ``--controller`` in the env of ``--preset`` (default ``resco``) and, every
``--every`` simulated seconds, counts the vehicles that stand (speed < 0.1 m/s) on a junction's
internal lanes for more than ``--stuck`` seconds while the edge they go to next holds fewer
vehicles than it has lanes: they do not wait for space, they wait for each other (a deadlock
SUMO resolves only by teleporting, or by ``--ignore-junction-blocker``). Prints one line per
check (halting vehicles in the network, such stuck vehicles, per junction) and, for the first
check that finds any, every stuck vehicle with its internal lane and exit; then the episode's
metrics. It also reports rings of vehicles, all standing for more than ``--stuck`` s, each the
next one's leader (:meth:`marl_tsc.sim.Simulation.waiting_rings`, what the metric
``deadlocked`` counts): a deadlock no signal can release, since none of them can move first (on
cologne3 four vehicles on the 10.76-m edges ``241660955#13`` / ``-241660955#13``, U-turning
both ways; docs/cities.md, "Junction deadlocks"). SUMO resolves it only by teleporting.
Under a preset with ``release_rings`` it also lists each ring the env broke: the vehicle moved,
from and to which lane, and whether that lane leads to the next edge of its route
(:attr:`marl_tsc.sim.Simulation.releases`); ``--census`` counts them over the seeds, and
counts a run in which the env broke a ring as a run with a ring, though the env's check (every
60 s) breaks it before this script's (every ``--every`` s) can see it standing.
``--options`` passes the controller's settings as JSON (a tuned baseline's row of
``tuned.json``). ``--sumo-arg`` adds SUMO options (e.g.
``--sumo-arg=--ignore-junction-blocker --sumo-arg=60``).
"""

from __future__ import annotations

import argparse
from collections import Counter

from marl_tsc.evaluation import evaluation_run
from marl_tsc.files import json_object
from marl_tsc.isolation import in_fresh_simulator
from marl_tsc.presets import load_preset


def stuck_vehicles(api: object, stuck_s: float) -> list[dict]:
    """Vehicles standing on internal lanes for more than ``stuck_s`` s whose next edge has room
    (fewer vehicles than lanes); each with its vehicle id, internal lane, wait (s) and exit."""
    found = []
    for vehicle in api.vehicle.getIDList():
        lane = api.vehicle.getLaneID(vehicle)
        if not lane.startswith(":") or api.vehicle.getSpeed(vehicle) >= 0.1:
            continue
        wait = api.vehicle.getWaitingTime(vehicle)
        route, index = api.vehicle.getRoute(vehicle), api.vehicle.getRouteIndex(vehicle)
        exit_edge = route[index + 1] if index + 1 < len(route) else None
        if wait <= stuck_s or exit_edge is None:
            continue
        if api.edge.getLastStepVehicleNumber(exit_edge) < api.edge.getLaneNumber(exit_edge):
            found.append({"vehicle": vehicle, "lane": lane, "wait_s": wait, "exit": exit_edge})
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", required=True, help="scenario (.sumocfg, or a named network)")
    parser.add_argument("--controller", default="max_pressure")
    parser.add_argument("--checkpoint", help="model of --controller dqn")
    parser.add_argument("--preset", default="resco", help="the env options (default: resco)")
    parser.add_argument(
        "--seed", type=int, nargs="+", default=[100000], help="SUMO seed(s) (evaluation run r: 100000 + r)"
    )
    parser.add_argument("--every", type=int, default=300, help="seconds between checks")
    parser.add_argument("--stuck", type=float, default=60.0, help="seconds standing that count as stuck")
    parser.add_argument("--options", default="{}", help="the controller's settings, as JSON")
    parser.add_argument("--sumo-arg", action="append", default=[], help="an extra SUMO argument")
    parser.add_argument("--census", action="store_true", help="print only each seed's ring and a census")
    parser.add_argument(
        "--watch",
        action="append",
        default=[],
        metavar="VEHICLE=EDGE",
        help="print when VEHICLE first reached EDGE of its route (s, to the decision step)",
    )
    args = parser.parse_args(argv)
    options = dict(load_preset(args.preset).env)
    options["sumo_args"] = [*options.get("sumo_args", []), *args.sumo_arg]
    try:
        settings = json_object("--options", args.options)
    except ValueError as err:
        raise SystemExit(str(err)) from err
    if args.checkpoint:
        settings["checkpoint"] = args.checkpoint
    malformed = [w for w in args.watch if w.count("=") != 1 or not all(w.split("="))]
    if malformed:
        raise SystemExit(f"--watch expects VEHICLE=EDGE (e.g. 82062_389_0=-241660955#16), got {malformed}")
    found = {}
    for seed in args.seed:
        # each episode where libsumo never simulated, as evaluation runs it: the same numbers
        found[seed] = in_fresh_simulator(inspect_episode, (args, options, settings, seed))
    if args.census:
        rings = [run["ring"] for run in found.values() if run["ring"]]
        members = Counter(v for ring in rings for v in ring["vehicles"])
        census = dict(members.most_common())
        # under release_rings the env breaks a ring at its own 60-s check, often before this
        # script's check (every --every s) sees it standing: such a run counts as ringed too
        released = sum(1 for run in found.values() if run["releases"] and not run["ring"])
        seen = f" ({released} broken by the env before a check here saw them)" if released else ""
        print(
            f"{len(rings) + released} of {len(found)} runs with a ring{seen}; "
            f"vehicles in rings seen standing (runs): {census}"
        )
        moves = [move for run in found.values() for move in run["releases"]]
        if moves:
            landed = dict(Counter(move["to_lane"] for move in moves).most_common())
            leading = sum(move["leads_on"] for move in moves)
            print(
                f"{len(moves)} rings broken, {leading} onto a lane leading on along the route; "
                f"landed on (moves): {landed}"
            )
        if len(args.watch) == 2:  # which of the two watched vehicles got there first, with or without a ring
            first, second = (w.split("=")[0] for w in args.watch)
            orders = Counter(
                (_order(run["reached"], first, second), run["ring"] is not None) for run in found.values()
            )
            for (order, ringed), runs in sorted(orders.items()):
                print(f"{first} {order} {second}: {runs} runs, {'with' if ringed else 'without'} a ring")
    return 0


def _order(reached: dict[str, float], first: str, second: str) -> str:
    if first not in reached or second not in reached:
        return "(one not seen)"
    if reached[first] == reached[second]:
        return "with"
    return "before" if reached[first] < reached[second] else "after"


def inspect_episode(job: tuple[argparse.Namespace, dict, dict, int]) -> dict:
    """One episode of the controller on SUMO seed ``seed``, checked every ``--every`` s:
    ``ring``, the first ring found (its time, s, lanes and vehicle ids) or None, ``reached``,
    the time (s) each ``--watch`` vehicle first reached its edge, and ``releases``, the rings
    the env broke (:attr:`marl_tsc.sim.Simulation.releases`; empty without ``release_rings``)."""
    args, options, settings, seed = job
    # the env options evaluation gives this controller (a program to load, a model's own options)
    env, controller = evaluation_run(args.net, args.controller, settings, options, seed)
    observations, infos = env.reset(seed=seed)
    controller.reset(env, seed)
    simulation = env.simulation  # the env lets go of it when the episode ends; its releases stay
    show = print if not args.census else (lambda *_: None)
    next_check, listed, first_ring = env.scenario.begin + args.every, False, None
    watched = dict(w.split("=", 1) for w in args.watch)
    reached: dict[str, float] = {}
    while env.agents:
        observations, _, _, _, infos = env.step(controller.act(observations, infos))
        if env.agents and len(reached) < len(watched):
            _note_arrivals(env.simulation.api, watched, reached, env.simulation.time())
        if not env.agents or env.simulation.time() < next_check:
            continue
        next_check += args.every
        api = env.simulation.api
        stuck = stuck_vehicles(api, args.stuck)
        halting = sum(
            api.edge.getLastStepHaltingNumber(e) for e in api.edge.getIDList() if not e.startswith(":")
        )
        junctions = Counter(v["lane"][1:].rsplit("_", 2)[0] for v in stuck)
        rings = env.simulation.waiting_rings(args.stuck)
        show(
            f"t={env.simulation.time():.0f} s: {halting} halting, "
            f"{len(stuck)} stuck inside junctions {dict(junctions)}, "
            f"{sum(map(len, rings))} in {len(rings)} waiting ring(s)"
        )
        if rings and first_ring is None:
            lanes = sorted({api.vehicle.getLaneID(v) for ring in rings for v in ring})
            vehicles = sorted(v for ring in rings for v in ring)
            first_ring = {"time": env.simulation.time(), "lanes": lanes, "vehicles": vehicles}
            for ring in rings:
                show("    ring:", " -> ".join(f"{v} on {api.vehicle.getLaneID(v)}" for v in ring))
        if stuck and not listed:
            listed = True
            for v in stuck:
                where = f"on {v['lane']}, standing {v['wait_s']:.0f} s"
                show(f"    {v['vehicle']} {where}, exit {v['exit']} has room")
    metrics = next(iter(infos.values()))["metrics"]
    releases = list(simulation.releases)
    env.close()
    show("episode:", {k: round(metrics[k], 2) for k in ("delay", "avg_queue", "throughput", "final_queue")})
    if first_ring:
        where = f"first at t={first_ring['time']:.0f} s on {first_ring['lanes']}: {first_ring['vehicles']}"
    print(f"seed {seed}: delay {metrics['delay']:.1f} s/veh, waiting ring: {where if first_ring else 'none'}")
    for move in releases:
        leads = "leads on" if move["leads_on"] else "does not lead to its next edge"
        where = f"{move['vehicle']} moved from {move['from_lane']} to {move['to_lane']}"
        print(f"    ring broken at t={move['time']:.0f} s: {where} ({leads})")
    if watched:
        times = (f"{v} {watched[v]} at {reached.get(v, float('nan')):.0f}" for v in watched)
        print("    reached:", ", ".join(times))
    return {"ring": first_ring, "reached": reached, "releases": releases}


def _note_arrivals(api: object, watched: dict[str, str], reached: dict[str, float], now: float) -> None:
    """Record ``now`` for each watched vehicle in the network whose route index has reached the
    first occurrence of its watched edge."""
    present = set(api.vehicle.getIDList())
    for vehicle, edge in watched.items():
        if vehicle in reached or vehicle not in present:
            continue
        route = api.vehicle.getRoute(vehicle)
        if edge not in route:
            raise SystemExit(f"--watch {vehicle}={edge}: its route {route} has no edge {edge}")
        if api.vehicle.getRouteIndex(vehicle) >= route.index(edge):
            reached[vehicle] = now


if __name__ == "__main__":
    raise SystemExit(main())
