"""Simulator speed: bare libsumo stepping against the marl_tsc env loop, on the same scenario.

    python -m experiments.speed --nets single arterial5 grid3x3 grid10x10 --repeats 3 --out results/speed
    python -m experiments.speed --nets grid3x3 ../shared/scenarios/cologne3/cologne3.sumocfg --delta 5 \
        --sumo-rl --out results/speed_sumo_rl

For each network, demand P1, seed and horizon, and each repeat, in a fresh process each:
(a) ``raw``: libsumo started on the same files and stepped ``horizon`` times with no queries
(the network's own signal program runs);
(b) ``env``: ``TrafficSignalEnv`` with uniformly random valid actions (every agent, every
decision step), recording every signal state it sets and when;
(c) ``replay``: bare libsumo again, setting exactly the signal states (b) set, at the same
seconds, and nothing else: the same traffic as (b) without any of marl_tsc's work.
Random phases congest the network, so SUMO itself steps slower in (b) than in (a); env / replay
is the env's own overhead, env / raw is what the issue's ratio asks for.
(d) ``sumo_rl`` (with ``--sumo-rl``, when the ``sumo-rl`` package is installed): sumo-rl's
``SumoEnvironment`` in its native multi-agent API on libsumo (``LIBSUMO_AS_TRACI=1``), uniformly
random actions, the same files, seed, horizon, decision interval and yellow time, its default
observation, reward and info, constructed outside the timer; its ``num_seconds`` is a duration after
``begin_time``. ``--timing fixed_step`` gives the env sumo-rl's step semantics (every step
``delta`` s, the yellow inside it), so both make the same number of decisions. Every mode's
simulated seconds are read from its own clock and asserted equal (within
one decision step). ``--same-traffic``: the lights run the network's own programs in both envs.
A ``.sumocfg`` network runs from its own begin time. Reports simulated
seconds per wall second, decisions per second (agent decisions), both ratios, the peak
resident memory of the process, and env / raw in process CPU time (on a shared VM, steal time
and other load move the wall clock, not the CPU time of the process); the median over repeats
with min and max. ``env / its own SUMO time``: the env's wall time over the seconds the same run
spent inside SUMO, loading the network (``start``, which raw and replay pay too) and in
``simulationStep`` (``env.sumo_seconds``): the overhead measured on one clock in one process,
so it does not move with the machine's speed between runs (it leaves out what the
subscriptions cost inside SUMO's step, which ``raw`` does not pay). Random actions are drawn
for all agents at once, among each agent's valid actions (found once per episode), in both envs:
the driver's own cost was 4% of the env's wall on grid3x3 when it scanned every mask every
decision. ``sumo-rl / its own SUMO time``: the same for sumo-rl (libsumo's ``start`` and
``simulationStep``, timed where sumo-rl calls them): with random phases the two envs
make different traffic, and these two ratios compare their own costs, each on its own traffic.
On the same traffic, raw / sumo-rl wall is the most any env could gain over sumo-rl. Writes
``speed.csv`` and ``speed.md``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import resource
import statistics
import time
from pathlib import Path


def measure(task: dict) -> dict:
    """One timing in this (fresh) process."""
    import numpy as np

    from experiments.timers import timed
    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.scenario import is_named
    from marl_tsc.sim import SimConfig, Simulation, load_libsumo, sumo_home

    # import the simulator before any clock starts: every mode pays it outside the timing
    if task["mode"] == "sumo_rl":
        import os

        os.environ["LIBSUMO_AS_TRACI"] = "1"
        os.environ.setdefault("SUMO_HOME", str(sumo_home()))
        from sumo_rl import SumoEnvironment
        from sumo_rl.environment import env as peer_module

        peer_sumo: dict[str, float] = {}  # seconds sumo-rl spends inside SUMO: its start and its steps
        peer_traci = peer_module.traci  # libsumo's functions, as sumo-rl calls them
        peer_traci.start = timed(peer_sumo, "sumo", peer_traci.start)
        peer_traci.simulationStep = timed(peer_sumo, "sumo", peer_traci.simulationStep)
    else:
        load_libsumo()
    demand = "P1" if is_named(task["net"]) else None
    timing = {"delta": task["delta"], "yellow": task["yellow"], "phases": task["phases"]}
    timing["backend"] = task.get("backend", "libsumo")
    timing["timing"] = task.get("timing", "paper")
    if task.get("same_traffic"):
        timing["sumo_program"] = "network"  # the network's own programs run the lights: same traffic
    env = TrafficSignalEnv(net=task["net"], demand=demand, horizon=task["horizon"], **timing)
    begin = env.scenario.begin
    files = env.scenario.net_file, env.scenario.route_files
    config = SimConfig(*files, seed=task["seed"], lanes=(), begin=begin)
    log = Path(task["out"]) / f"signals-{Path(task['net']).name}-{task['repeat']}.json"
    decisions = 0
    start = time.perf_counter()
    cpu_start = time.process_time()
    if task["mode"] == "raw":
        with Simulation(config) as sim:
            step = sim.api.simulationStep
            for _ in range(task["horizon"]):
                step()
    elif task["mode"] == "sumo_rl":
        peer = SumoEnvironment(  # constructed outside the timer, as the env is
            net_file=str(files[0]),
            route_file=",".join(str(f) for f in files[1]),
            begin_time=int(begin),
            num_seconds=task["horizon"],  # sumo-rl: a duration after begin_time
            delta_time=task["delta"],
            yellow_time=task["yellow"],
            sumo_seed=task["seed"],
            sumo_warnings=False,
            fixed_ts=bool(task.get("same_traffic")),
        )
        start = time.perf_counter()
        cpu_start = time.process_time()
        peer.reset()
        rng = np.random.default_rng(task["seed"])
        done = False
        sizes = [peer.action_spaces(ts).n for ts in peer.ts_ids]
        while not done:
            actions = dict(zip(peer.ts_ids, rng.integers(0, sizes).tolist(), strict=True))
            _, _, dones, _ = peer.step(actions)
            decisions += len(actions)
            done = dones["__all__"]
        simulated = peer.sim_step - begin
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
        in_sumo = peer_sumo.get("sumo", 0.0)
        peer.close()
        start = time.perf_counter() - wall
        cpu_start = time.process_time() - cpu
    elif task["mode"] == "replay":
        changes: dict[int, list] = {}
        for t, tls, state in json.loads(log.read_text()):
            changes.setdefault(round(t - begin), []).append((tls, state))
        start = time.perf_counter()
        cpu_start = time.process_time()
        with Simulation(config) as sim:
            step, set_state = sim.api.simulationStep, sim.api.trafficlight.setRedYellowGreenState
            for t in range(task["horizon"]):
                for tls, state in changes.get(t, ()):
                    set_state(tls, state)
                step()
    else:
        shown: list[tuple[float, str, str]] = []
        original = Simulation.set_signal_state

        def record(self, tls_id: str, state: str) -> None:
            shown.append((self.time(), tls_id, state))
            original(self, tls_id, state)

        Simulation.set_signal_state = record
        loading: dict[str, float] = {}  # the seconds SUMO spends loading the network, as raw and replay do
        Simulation.start = timed(loading, "start", Simulation.start)
        rng = np.random.default_rng(task["seed"])
        _, infos = env.reset(seed=task["seed"])
        # an agent's valid actions do not change within an episode: draw among them as sumo-rl's
        # loop below draws among its n, without a mask scan per agent and decision
        valid = [np.flatnonzero(infos[a]["action_mask"]).tolist() for a in env.agents]
        sizes = [len(v) for v in valid]
        while env.agents:
            draws = rng.integers(0, sizes)
            actions = {a: v[k] for a, v, k in zip(env.agents, valid, draws.tolist(), strict=True)}
            _, _, _, _, infos = env.step(actions)
            decisions += len(actions)
        simulated = next(iter(infos.values()))["time"] - begin
        wall = time.perf_counter() - start
        in_sumo = env.sumo_seconds + loading.get("start", 0.0)
        cpu = time.process_time() - cpu_start
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(json.dumps(shown))
        start = time.perf_counter() - wall
        cpu_start = time.process_time() - cpu
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    if task["mode"] in ("raw", "replay"):
        simulated = task["horizon"]  # stepped exactly that many 1-s steps
    # like for like: every mode must have simulated the same seconds (sumo-rl ends within a step)
    if abs(simulated - task["horizon"]) > task["delta"]:
        raise AssertionError(
            f"{task['mode']} on {task['net']} simulated {simulated} s, not {task['horizon']} s"
        )
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {
        **task,
        "agents": len(env.possible_agents),
        "wall_s": wall,
        "cpu_s": cpu,
        "sumo_s": in_sumo if task["mode"] in ("env", "sumo_rl") else float("nan"),
        "simulated_s": simulated,
        "sim_s_per_s": simulated / wall,
        "decisions_per_s": decisions / wall,
        "peak_mib": peak_mib,
    }


def main(argv: list[str] | None = None) -> int:
    from marl_tsc.files import write_csv, write_text

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--nets", nargs="+", default=["single", "arterial5", "grid3x3", "grid10x10"])
    parser.add_argument("--horizon", type=int, default=1800)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/speed"))
    parser.add_argument("--delta", type=int, default=10, help="decision interval, s")
    parser.add_argument("--yellow", type=int, default=3, help="yellow time, s")
    parser.add_argument(
        "--phases", default="auto", help="env action sets: auto, paper, program (sumo-rl uses the program's)"
    )
    parser.add_argument("--sumo-rl", action="store_true", help="also time sumo-rl's env (if installed)")
    parser.add_argument("--backend", default="libsumo", help="the env's SUMO client: libsumo or traci")
    parser.add_argument(
        "--timing",
        default="paper",
        help="the env's timing: paper, or fixed_step (every step delta s, yellow inside: sumo-rl's and "
        "RESCO's semantics)",
    )
    parser.add_argument(
        "--same-traffic",
        action="store_true",
        help="both envs run the network's own programs (marl_tsc sumo_program='network', sumo-rl "
        "fixed_ts=True), so the traffic does not depend on random phases",
    )
    args = parser.parse_args(argv)
    modes = ("raw", "env", "replay") + (("sumo_rl",) if args.sumo_rl else ())
    tasks = [
        {
            "net": net,
            "mode": mode,
            "repeat": k,
            "seed": args.seed,
            "horizon": args.horizon,
            "delta": args.delta,
            "yellow": args.yellow,
            "phases": args.phases,
            "same_traffic": args.same_traffic,
            "backend": args.backend,
            "timing": args.timing,
            "out": str(args.out),
        }
        for net in args.nets
        for k in range(args.repeats)
        for mode in modes  # replay reads the signals env recorded: keep this order
    ]
    context = multiprocessing.get_context("spawn")
    with context.Pool(1, maxtasksperchild=1) as pool:  # one process per timing, one at a time
        rows = pool.map(measure, tasks, chunksize=1)
    write_csv(args.out / "speed.csv", rows)
    lines = [
        "| network | agents | raw sim-s/s | replay sim-s/s | env sim-s/s | env / raw | env / replay "
        "| decisions/s | peak MiB (env) | env / raw, CPU time | env / its own SUMO time |"
        + (
            " sumo-rl sim-s/s | sumo-rl decisions/s | sumo-rl / its own SUMO time "
            "| env speed-up over sumo-rl, decisions/s | env speed-up over sumo-rl, sim-s/s |"
            if args.sumo_rl
            else ""
        ),
        "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|---|---|---|" if args.sumo_rl else ""),
    ]
    for net in args.nets:
        raw = [r for r in rows if r["net"] == net and r["mode"] == "raw"]
        env = [r for r in rows if r["net"] == net and r["mode"] == "env"]
        replay = [r for r in rows if r["net"] == net and r["mode"] == "replay"]
        ratios = [e["wall_s"] / r["wall_s"] for e, r in zip(env, raw, strict=True)]
        overhead = [e["wall_s"] / r["wall_s"] for e, r in zip(env, replay, strict=True)]
        cpu_ratios = [e["cpu_s"] / r["cpu_s"] for e, r in zip(env, raw, strict=True)]
        own = [e["wall_s"] / e["sumo_s"] for e in env]  # one run, one clock: immune to machine drift

        def spread(values: list[float], fmt: str = ".0f") -> str:
            return f"{statistics.median(values):{fmt}} [{min(values):{fmt}}, {max(values):{fmt}}]"

        line = (
            f"| {Path(net).name} | {env[0]['agents']} | {spread([r['sim_s_per_s'] for r in raw])} | "
            f"{spread([r['sim_s_per_s'] for r in replay])} | {spread([e['sim_s_per_s'] for e in env])} | "
            f"{spread(ratios, '.2f')} | {spread(overhead, '.2f')} | "
            f"{spread([e['decisions_per_s'] for e in env])} | {spread([e['peak_mib'] for e in env])} | "
            f"{spread(cpu_ratios, '.2f')} | {spread(own, '.2f')} |"
        )
        if args.sumo_rl:
            peer = [r for r in rows if r["net"] == net and r["mode"] == "sumo_rl"]
            speedup = {
                k: [e[k] / p[k] for e, p in zip(env, peer, strict=True)]
                for k in ("decisions_per_s", "sim_s_per_s")
            }
            rates = [spread([p[k] for p in peer]) for k in ("sim_s_per_s", "decisions_per_s")]
            peer_own = spread([p["wall_s"] / p["sumo_s"] for p in peer], ".2f")
            line += (
                f" {rates[0]} | {rates[1]} | {peer_own} | {spread(speedup['decisions_per_s'], '.2f')} "
                f"| {spread(speedup['sim_s_per_s'], '.2f')} |"
            )
        lines.append(line)
    traffic = "the network's own programs (same traffic)" if args.same_traffic else "random phases"
    note = f"Median [min, max] over repeats; lights: {traffic}; env timing {args.timing}."
    text = "\n".join(lines) + f"\n\n{note}\n"
    write_text(args.out / "speed.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
