"""Ablation of learner settings on the paper intersection, over training seeds.

    python -m experiments.ablation --out results/ablation --episodes 60 --seeds 0 1 --runs 20 \
        --variant paper \
        --variant "adam: optimizer=adam learning_rate=0.001 gamma=0.99 obs_scale=0.1 reward_scale=0.1"

Each ``--variant`` is ``NAME: key=value ...`` over the ``paper`` preset: keys of the [dqn] table
or of the env (``delta``, ``reward``, ``observation``). Every (variant, seed) trains in its own
process; the final model is then evaluated greedily on ``--runs`` validation seeds (200000 + r,
disjoint from the evaluation seeds) on the training pattern. Writes ``ablation.csv`` (one row per
variant and seed) and ``ablation.md`` (mean, std and worst seed per variant) into ``--out``.
A model counts as gridlocked when its mean queue exceeds ``marl_tsc.metrics.GRIDLOCK_QUEUE``
(2 veh/lane), the definition every study uses (rounds 1-4 of docs/ablation.md used a mean final
queue above 30 vehicles).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from marl_tsc.dqn import DQNConfig
from marl_tsc.executor import LocalPool
from marl_tsc.files import write_csv, write_text
from marl_tsc.metrics import gridlocked
from marl_tsc.presets import load_preset
from marl_tsc.seeds import validation_seed
from marl_tsc.training import TrainConfig, train

DQN_KEYS = {f.name for f in fields(DQNConfig)}


def parse_variant(text: str) -> tuple[str, dict, dict]:
    """``"name: k=v k=v"`` -> (name, dqn overrides, env overrides); values parsed as JSON."""
    name, _, rest = text.partition(":")
    dqn, env = {}, {}
    for item in rest.split():
        key, _, value = item.partition("=")
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        (dqn if key in DQN_KEYS else env)[key] = parsed
    return name.strip(), dqn, env


def job(task: dict) -> dict:
    from marl_tsc.controllers import DQNController
    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.episode import run_episode

    base = load_preset("paper")
    dqn = replace(base.dqn, **task["dqn"])
    env_options = {**base.env, **task["env"]}
    if task.get("horizon"):
        env_options["horizon"] = task["horizon"]
    out = Path(task["out"]) / f"{task['variant']}__{task['seed']}"
    config = TrainConfig(
        net="single",
        demand=task["demand"],
        episodes=task["episodes"],
        seed=task["seed"],
        env_options=env_options,
        dqn=dqn,
        checkpoint=out / "model.pt",
        tensorboard=out / "tensorboard",
    )
    agent = train(config)
    write_csv(out / "training.csv", agent.log)
    controller = DQNController(out / "model.pt")
    env = TrafficSignalEnv(net="single", demand=task["demand"], **env_options)
    metrics = [run_episode(env, controller, validation_seed(r)) for r in range(task["runs"])]
    env.close()
    mean = {k: float(np.mean([m[k] for m in metrics])) for k in ("avg_queue", "avg_wait", "final_queue")}
    return {
        "variant": task["variant"],
        "seed": task["seed"],
        **mean,
        "gridlock": gridlocked(mean["avg_queue"]),
        "last_train_queue": agent.log[-1]["avg_queue"],
        "settings": json.dumps({**task["dqn"], **task["env"]}),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("results/ablation"))
    parser.add_argument("--demand", default="P1")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--runs", type=int, default=20, help="validation runs per trained model")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--variant", action="append", default=[], help="NAME: key=value ... (repeatable)")
    parser.add_argument("--horizon", type=int, default=None, help="episode seconds (default: the preset's)")
    args = parser.parse_args(argv)
    variants = [parse_variant(v) for v in (args.variant or ["paper"])]
    tasks = [
        {
            "variant": name,
            "dqn": dqn,
            "env": env,
            "seed": seed,
            "demand": args.demand,
            "episodes": args.episodes,
            "runs": args.runs,
            "out": str(args.out),
            "horizon": args.horizon,
        }
        for name, dqn, env in variants
        for seed in args.seeds
    ]
    rows = []
    for outcome in LocalPool(args.workers).run(job, tasks):
        if outcome.error:
            print(
                f"failed {outcome.task['variant']} seed {outcome.task['seed']}: {outcome.error}",
                file=sys.stderr,
            )
            continue
        rows.append(outcome.result)
        r = outcome.result
        print(
            f"{r['variant']:>16} seed {r['seed']}: queue {r['avg_queue']:.2f} wait {r['avg_wait']:.1f} "
            f"final {r['final_queue']:.0f}",
            flush=True,
        )
    rows.sort(key=lambda r: (r["variant"], r["seed"]))
    write_csv(args.out / "ablation.csv", rows)
    lines = [
        f"# Ablation on single/{args.demand}: {args.episodes} episodes, seeds {args.seeds}, "
        f"{args.runs} validation runs",
        "",
        "| variant | settings | queue mean ± std | wait mean ± std | worst seed queue | gridlocked seeds |",
        "|---|---|---|---|---|---|",
    ]
    for name, _, _ in variants:
        mine = [r for r in rows if r["variant"] == name]
        if not mine:
            continue
        q = np.array([r["avg_queue"] for r in mine])
        w = np.array([r["avg_wait"] for r in mine])
        lines.append(
            f"| {name} | `{mine[0]['settings']}` | {q.mean():.2f} ± {q.std():.2f} | "
            f"{w.mean():.1f} ± {w.std():.1f} | {q.max():.2f} | "
            f"{sum(r['gridlock'] for r in mine)}/{len(mine)} |"
        )
    write_text(args.out / "ablation.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
