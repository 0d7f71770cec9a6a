"""The ``marl-tsc`` command: one entry point for every command line of the package.

    marl-tsc run --net grid3x3                      # = python -m marl_tsc.run --net grid3x3
    marl-tsc benchmark --net my.sumocfg --out DIR   # = python -m marl_tsc.benchmark ...
    marl-tsc presets                                # the shipped presets and their purpose

Each subcommand is the ``main`` of its module, with the same options (``marl-tsc SUB --help``);
``python -m marl_tsc.SUB`` keeps working. A subcommand's module is imported only when it runs,
so ``marl-tsc --help`` starts no simulator and loads no torch.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from marl_tsc import __version__
from marl_tsc.signals import stop_on_signals

SUBCOMMANDS: dict[str, str] = {
    "run": "train shared-weight DQN agents on a network, then compare them with the baselines",
    "evaluate": "run controllers on common random numbers: per-episode CSV, summary, paired CIs",
    "benchmark": "a benchmark protocol: train, tune every baseline, evaluate, one report",
    "replicate": "the paper's single-intersection study (Guo et al., ITSC 2019)",
    "sweep": "a sweep file's networks x demands x controllers x seeds, on a process pool or Ray",
    "watch": "watch a trained model in sumo-gui, or record its frames headless",
    "presets": "list the shipped presets with their purpose, or print one resolved",
}
"""Subcommand -> one line of what it does; each is the module ``marl_tsc.<subcommand>``."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="marl-tsc",
        description="Multi-agent reinforcement-learning traffic-signal control on SUMO.",
        epilog="subcommands:\n"
        + "\n".join(f"  {name:<10} {what}" for name, what in SUBCOMMANDS.items())
        + "\n\n`marl-tsc SUBCOMMAND --help` lists its options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("subcommand", choices=sorted(SUBCOMMANDS), metavar="SUBCOMMAND")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="the subcommand's options")
    parser.add_argument("--version", action="version", version=f"marl_tsc {__version__}")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``marl-tsc SUBCOMMAND [options]``; returns the subcommand's exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:  # the subcommand parses every option after its name
        name, rest = argv[0], argv[1:]
    else:
        args = _parser().parse_args(argv)  # --help, --version, or an unknown subcommand (exit 2)
        name, rest = args.subcommand, args.args
    module = importlib.import_module(f"marl_tsc.{name}")
    stop_on_signals()  # SIGTERM, SIGHUP, SIGINT end the subcommand and every worker it started
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
