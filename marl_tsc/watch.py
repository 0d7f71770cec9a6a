"""Watch any controller drive the junctions in sumo-gui, or record its frames headless.

    python -m marl_tsc.watch --net single --demand P1 --controller max_pressure
    python -m marl_tsc.watch --checkpoint results/run/grid3x3__P1__0/model.pt       # a trained model
    python -m marl_tsc.watch --checkpoint model.pt --frames clip/ --horizon 600     # PNGs, no screen

A checkpoint brings the network, demand and env options it was trained with (override them with
the flags). ``--frames DIR`` renders with ``render_mode="rgb_array"`` (drawn from SUMO's
geometry: no display needed) and writes one PNG per decision step, ``DIR/frame_00001.png`` ...; make a
clip with e.g. ``ffmpeg -framerate 5 -i DIR/frame_%05d.png clip.mp4``. The episode is the same
as in the evaluation loop: same seed, same arrivals, same metrics.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_tsc.controllers import ControllerError, make_controller
from marl_tsc.env import TrafficSignalEnv
from marl_tsc.episode import run_episode
from marl_tsc.learner import load_checkpoint, trained_run
from marl_tsc.seeds import EVALUATION_BASE
from marl_tsc.signals import as_command
from marl_tsc.sim import SimulationError


def watch(
    net: str | None = None,
    demand: str | None = None,
    controller: str = "dqn",
    checkpoint: Path | None = None,
    seed: int = EVALUATION_BASE,
    frames: Path | None = None,
    env_options: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Run one episode in sumo-gui (or headless with ``frames``); returns its metrics.

    The episode is the evaluation's (:func:`marl_tsc.episode.run_episode`): the controller gets
    the same env options, SUMO program and seed as when it is evaluated."""
    options: dict[str, Any] = {}
    routes = None
    if checkpoint is not None:
        trained = trained_run(load_checkpoint(Path(checkpoint)))
        net = net or trained.get("net")
        demand = demand or trained.get("demand")
        options |= trained.get("env_options", {})
        routes = list(trained.get("route_files", ())) or None
    options |= env_options or {}
    if net is None:
        raise ValueError("give --net (or a --checkpoint that names its network)")
    policy = make_controller(controller, **({"checkpoint": str(checkpoint)} if checkpoint else {}))
    mode = "rgb_array" if frames is not None else "human"
    probe = TrafficSignalEnv(net=net, demand=demand, route_files=routes, **options)
    options |= policy.env_options(probe.scenario, probe.network, options)
    env = TrafficSignalEnv(net=net, demand=demand, route_files=routes, render_mode=mode, **options)
    count = 0

    def record(env: Any, infos: dict) -> None:
        nonlocal count
        from matplotlib.image import imsave

        count += 1
        Path(frames).mkdir(parents=True, exist_ok=True)
        imsave(Path(frames) / f"frame_{count:05d}.png", env.render())

    try:
        return run_episode(env, policy, seed, record if frames is not None else None)
    finally:
        env.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="marl-tsc watch",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--net", default=None, help="network (default: the checkpoint's)")
    parser.add_argument("--demand", default=None, help="demand (default: the checkpoint's)")
    parser.add_argument("--controller", default=None, help="controller name (default: dqn with --checkpoint)")
    parser.add_argument("--checkpoint", type=Path, default=None, help="a model written by training")
    parser.add_argument("--seed", type=int, default=100000, help="SUMO seed (default: evaluation run 0)")
    parser.add_argument("--frames", type=Path, default=None, help="write PNG frames here instead of a window")
    parser.add_argument("--horizon", type=int, default=None, help="episode length, s")
    args = parser.parse_args(argv)
    controller = args.controller or ("dqn" if args.checkpoint else "max_pressure")
    options = {"horizon": args.horizon} if args.horizon else {}
    try:
        metrics = watch(args.net, args.demand, controller, args.checkpoint, args.seed, args.frames, options)
    except (ValueError, TypeError, OSError, ControllerError, SimulationError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print({k: round(v, 2) for k, v in metrics.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(as_command(main))
