"""Evaluate controllers with common random numbers: the command line of :mod:`marl_tsc.evaluation`.

    python -m marl_tsc.evaluate --net single --demand P1 P2 P3 P4 \\
        --controllers fixed actuated delay_based max_pressure lqf random --runs 100 --out results/eval
    python -m marl_tsc.evaluate --controllers dqn max_pressure --set dqn.checkpoint='"model.pt"'

Run r of every controller uses SUMO seed ``seed + r``, so all controllers see identical arrivals.
A trained model runs in the env it was trained in (its observation, reward, delta, yellow and
phases come from its checkpoint); a flag that contradicts them is an error naming both values.
Output in ``--out``: episodes.csv, summary.csv, paired.csv, box plots, report.md
(:mod:`marl_tsc.evaluation`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_tsc.controllers import BASELINES
from marl_tsc.evaluation import EVALUATION_SEED, evaluate
from marl_tsc.executor import ExecutorError, add_arguments
from marl_tsc.signals import as_command
from marl_tsc.tables import summary_table


def _controller_options(pairs: Sequence[str]) -> dict[str, dict]:
    options: dict[str, dict] = {}
    for pair in pairs:
        try:
            target, value = pair.split("=", 1)
            controller, key = target.split(".", 1)
            parsed: Any = json.loads(value)
        except ValueError as err:
            raise SystemExit(
                f"--set expects CONTROLLER.OPTION=VALUE (e.g. actuated.max_green=45), got {pair!r}"
            ) from err
        options.setdefault(controller, {})[key] = tuple(parsed) if isinstance(parsed, list) else parsed
    return options


def _forced(options: dict[str, dict]) -> dict[str, dict]:
    """``force`` for every trained model among the controller options (those with a checkpoint)."""
    return {name: {**o, "force": True} if "checkpoint" in o else o for name, o in options.items()}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--net", default="single", help="network name, .sumocfg or .net.xml path (default: single)"
    )
    parser.add_argument(
        "--demand",
        nargs="+",
        default=None,
        help="demand names (default P1..P4 for named networks, a .sumocfg's own routes) or route "
        "files for a .net.xml",
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=list(BASELINES),
        help=f"controllers to compare (default: the baselines {list(BASELINES)})",
    )
    parser.add_argument("--runs", type=int, default=100, help="episodes per controller and demand")
    parser.add_argument(
        "--seed", type=int, default=EVALUATION_SEED, help="SUMO seed of run 0 (run r: seed + r)"
    )
    parser.add_argument("--out", type=Path, default=Path("results/eval"), help="output folder")
    add_arguments(parser)
    parser.add_argument("--reference", default="delay_based", help="controller for paired differences")
    parser.add_argument(
        "--horizon", type=int, default=None, help="episode length, s (default: 1800, a .sumocfg's window)"
    )
    parser.add_argument(
        "--delta", type=int, default=None, help="green extension per decision, s (default 10, a model's own)"
    )
    parser.add_argument("--yellow", type=int, default=None, help="yellow time, s (default 3, a model's own)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="CONTROLLER.OPTION=VALUE",
        help="controller option, e.g. actuated.max_green=45 (repeatable)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="evaluate trained models on a network other than their own (a generalisation study; "
        "the report says so)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    given = {"horizon": args.horizon, "delta": args.delta, "yellow": args.yellow}
    env_options = {k: v for k, v in given.items() if v is not None}
    try:
        result = evaluate(
            args.net,
            args.demand,
            args.controllers,
            args.runs,
            args.out,
            workers=args.workers,
            seed=args.seed,
            reference=args.reference,
            env_options=env_options,
            controller_options=_forced(_controller_options(args.set))
            if args.force
            else _controller_options(args.set),
            progress=not args.no_progress,
            backend=args.backend,
            address=args.address,
        )
    except (ValueError, TypeError, OSError, ExecutorError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    demands = list(dict.fromkeys(r["demand"] for r in result.rows))
    for metric in ("avg_queue", "avg_wait", "delay"):
        print(
            f"\n{metric}: mean [95% CI]\n" + summary_table(result.summary, args.controllers, demands, metric)
        )
    print(f"\n{len(result.rows)} episodes in {args.out} ({result.ran} run now, {result.wall_s:.1f} s)")
    if result.failures:
        print(f"{len(result.failures)} episode(s) failed; see {result.files['report']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(as_command(main))
