"""What a training checkpoint costs, with the replay memory saved as tensors (today's format) or
as numpy arrays (checkpoints before 2026-12-18), on the same learner, in one process.

    python -m experiments.checkpoint_speed --obs-dim 97 --agents 7 --buffer 100000 --repeats 5

The learner has the shape of ingolstadt7 under preset ``resco_city`` by default (7 junctions,
observations of 97 values, a full memory of 100000 transitions: an 80-MB checkpoint), its memory
filled with vehicle counts drawn at random (Poisson, mean 0.5); ``--checkpoint model.pt`` times
the learner of a real training checkpoint instead. Each repeat writes the checkpoint once in each format (with
:func:`marl_tsc.learner.save_checkpoint`'s temporary file, fsync and rename) and reads each back
(:func:`marl_tsc.learner.load_checkpoint`), alternating which goes first; the two files must
restore the same memory. Prints the median seconds per operation and format, and the sizes.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from unittest import mock

import numpy as np
import torch

from marl_tsc.dqn import DQNConfig, ReplayBuffer
from marl_tsc.learner import Learner, learner_from_checkpoint, load_checkpoint, save_checkpoint


def numpy_state(buffer: ReplayBuffer) -> dict:
    """The memory's state as checkpoints before 2026-12-18 held it: copies of the numpy arrays."""
    return {
        **{k: getattr(buffer, k).copy() for k in ReplayBuffer.ARRAYS},
        "pos": buffer.pos,
        "full": buffer.full,
    }


def filled_learner(obs_dim: int, agents: int, buffer_size: int, seed: int) -> Learner:
    learner = Learner(
        obs_dim,
        4,
        agents,
        DQNConfig(buffer_size=buffer_size, batch_size=min(128, buffer_size), optimizer="adam"),
        seed,
    )
    rng, memory = np.random.default_rng(seed), learner.buffer
    memory.obs[:] = rng.poisson(0.5, memory.obs.shape)  # like counts of vehicles per lane
    memory.next_obs[:] = rng.poisson(0.5, memory.next_obs.shape)
    memory.actions[:] = rng.integers(0, 4, memory.actions.shape)
    memory.rewards[:] = -rng.poisson(3.0, memory.rewards.shape) / 10
    memory.full = True
    return learner


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--obs-dim", type=int, default=97)
    parser.add_argument("--agents", type=int, default=7)
    parser.add_argument("--buffer", type=int, default=100_000, help="transitions, all agents together")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--checkpoint", type=Path, help="time this training checkpoint's learner")
    args = parser.parse_args(argv)
    if args.checkpoint is not None:
        learner = learner_from_checkpoint(args.checkpoint)
        args.obs_dim, args.agents, args.buffer = learner.obs_dim, learner.n_agents, learner.config.buffer_size
    else:
        learner = filled_learner(args.obs_dim, args.agents, args.buffer, seed=0)
    formats = {"tensors": learner.buffer.state_dict, "numpy": lambda: numpy_state(learner.buffer)}
    seconds: dict[tuple[str, str], list[float]] = {(f, op): [] for f in formats for op in ("save", "load")}
    with tempfile.TemporaryDirectory() as folder:
        paths = {f: Path(folder) / f"{f}.pt" for f in formats}
        for repeat in range(args.repeats):
            order = list(formats) if repeat % 2 == 0 else list(formats)[::-1]
            for name in order:
                with mock.patch.object(learner.buffer, "state_dict", formats[name]):
                    start = time.perf_counter()
                    save_checkpoint(learner, paths[name])
                    seconds[name, "save"].append(time.perf_counter() - start)
            for name in order:
                start = time.perf_counter()
                state = load_checkpoint(paths[name])
                seconds[name, "load"].append(time.perf_counter() - start)
                restored = ReplayBuffer(args.buffer, args.agents, args.obs_dim, learner.n_actions)
                restored.load_state_dict(state["buffer"])
                for key in ReplayBuffer.ARRAYS:  # like for like: both files hold the same memory
                    if not np.array_equal(getattr(restored, key), getattr(learner.buffer, key)):
                        raise SystemExit(f"{name}: the restored memory differs in {key!r}")
        sizes = {f: p.stat().st_size / 1e6 for f, p in paths.items()}
    print(
        f"learner: {args.agents} agents, obs_dim {args.obs_dim}, memory {args.buffer} transitions, "
        f"torch {torch.__version__}, median of {args.repeats}"
    )
    print("| memory saved as | checkpoint MB | save s | load s |")
    print("|---|---|---|---|")
    for name in formats:
        save, load = (statistics.median(seconds[name, op]) for op in ("save", "load"))
        print(f"| {name} | {sizes[name]:.1f} | {save:.3f} | {load:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
