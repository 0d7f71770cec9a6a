"""Training throughput of the shared-weight DQN: where the wall time goes, and actor processes.

    python -m experiments.training_speed --net grid3x3 --episodes 3 --actors 0 1 2 --out results/tspeed
    python -m experiments.training_speed --net grid2x2 --preset city --horizon 0 --actors 0 1 --overlap

For each ``actors`` value K, in a fresh process: train ``episodes`` episodes of ``--preset``
(``robust`` by default; ``city`` is the benchmark's). K = 0: the simulation in the learner's
process; K >= 1: K actor processes (:mod:`marl_tsc.rollouts`). SUMO stepping is what every env
measures itself (the training log's ``sumo_s``: wall seconds inside SUMO's step, in whichever
process the env runs, summed over the K envs); timed inside the learner: the batched forward pass
choosing actions (``Learner.act``) and the learning steps (``learn_step``); the rest is env
bookkeeping, replay and (K >= 1) waiting for actors. With K > 1 envs stepping at once, the SUMO
share can pass 100%. ``--overlap`` adds each K >= 1 with ``overlap_learning`` (the learning step
runs while the actors simulate). Reports wall time, simulated seconds per wall second, agent
decisions per second and the fractions.
Writes ``training_speed.csv`` and ``training_speed.md``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def measure(task: dict) -> dict:
    """One training run in this (fresh) process, with timers around the three parts."""
    from dataclasses import replace

    from experiments.timers import timed
    from marl_tsc import dqn, learner, training
    from marl_tsc.presets import load_preset

    spent = {"act": 0.0, "learn": 0.0}
    learner.Learner.act = timed(spent, "act", learner.Learner.act)
    training.learn_step = timed(spent, "learn", dqn.learn_step)
    spec = load_preset(task.get("preset", "robust"))
    options = {**spec.env, **({"horizon": task["horizon"]} if task["horizon"] else {})}
    config = training.TrainConfig(
        net=task["net"],
        demand="P1",
        episodes=task["episodes"],
        seed=task["seed"],
        env_options=options,
        dqn=replace(spec.dqn),
        actors=task["actors"],
        overlap_learning=task.get("overlap", False),
        fresh_episodes=False,  # K = 0 in this process, as the rows of docs/BENCHMARKS.md were timed
    )
    start = time.perf_counter()
    agent = training.train(config)
    wall = time.perf_counter() - start
    sim_seconds = sum(row["seconds"] for row in agent.log)
    decisions = sum(v for row in agent.log for k, v in row.items() if k.startswith("action_"))
    return {
        **task,
        "agents": agent.n_agents,
        "wall_s": wall,
        "sim_s_per_s": sim_seconds / wall,
        "decisions_per_s": decisions / wall,
        "updates": agent.updates,
        "sumo_fraction": sum(row["sumo_s"] for row in agent.log) / wall,
        "act_fraction": spent["act"] / wall,
        "learn_fraction": spent["learn"] / wall,
    }


def main(argv: list[str] | None = None) -> int:
    from marl_tsc.files import write_csv, write_text

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--net", default="grid3x3")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--horizon", type=int, default=1800, help="seconds; 0: the preset's or scenario's")
    parser.add_argument("--preset", default="robust", help="a preset name or .toml path")
    parser.add_argument("--actors", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/training_speed"))
    parser.add_argument(
        "--overlap",
        action="store_true",
        help="also time each K >= 1 with overlap_learning (learn while actors step)",
    )
    args = parser.parse_args(argv)
    base = {
        "net": args.net,
        "episodes": args.episodes,
        "horizon": args.horizon,
        "seed": args.seed,
        "preset": args.preset,
    }
    tasks = [{**base, "actors": k, "overlap": False} for k in args.actors]
    if args.overlap:
        tasks += [{**base, "actors": k, "overlap": True} for k in args.actors if k >= 1]
    context = multiprocessing.get_context("spawn")
    # one fresh (non-daemonic: it may start actor processes) process per measurement
    with ProcessPoolExecutor(1, mp_context=context, max_tasks_per_child=1) as pool:
        rows = list(pool.map(measure, tasks))
    write_csv(args.out / "training_speed.csv", rows)
    lines = [
        f"Preset `{args.preset}` on {args.net}.\n\n"
        "| actors | overlap | agents | wall s | sim-s/s | decisions/s | updates | in SUMO step "
        "| act | learn |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sumo = f"{r['sumo_fraction']:.0%}"
        lines.append(
            f"| {r['actors']} | {'yes' if r['overlap'] else 'no'} | {r['agents']} | {r['wall_s']:.1f} | "
            f"{r['sim_s_per_s']:.0f} | {r['decisions_per_s']:.0f} | {r['updates']} | {sumo} | "
            f"{r['act_fraction']:.0%} | {r['learn_fraction']:.0%} |"
        )
    note = (
        "In SUMO step: the envs' own seconds inside SUMO's step (training log column sumo_s, "
        "measured in the actor processes too), summed, over the training's wall time."
    )
    text = "\n".join(lines) + f"\n\n{note}\n"
    write_text(args.out / "training_speed.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
