"""Bytes and seconds a training's checkpoints cost, with the replay memory written whole every
episode (the format before 2026-12-22) or as one segment per episode (today's), on the same
learner and the same transitions, in one process.

    python -m experiments.checkpoint_bytes --obs-dim 97 --agents 7 --buffer 100000 --steps 360 --episodes 100

The learner has the shape of ingolstadt7 under the ``city`` preset by default (7 junctions,
observations of 97 values, a memory of 100000 transitions: full after 40 of RESCO's one-hour
episodes of 360 decisions). Each episode adds ``--steps`` decisions of every junction (vehicle
counts drawn at random, Poisson mean 0.5) and writes a checkpoint in each format with
``model.prev.pt`` kept, as a training does: the whole memory inline
(:func:`marl_tsc.learner.save_state`), and segments (:func:`marl_tsc.learner.save_checkpoint`).
Bytes written are what this process passed to write() during each save (``wchar`` of
``/proc/self/io``; renames write none). Both must restore the same memory
at the end. Prints the total and the last episode's bytes and the median seconds per save.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from experiments.bytes_written import io_counters
from marl_tsc.dqn import DQNConfig, ReplayBuffer
from marl_tsc.learner import Learner, load_checkpoint, previous_checkpoint, save_checkpoint, save_state


def on_disk(folder: Path) -> int:
    """Bytes of every file under ``folder``."""
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def save_inline(learner: Learner, path: Path) -> None:
    """The checkpoint as it was written before segments: the whole memory inside it."""
    state = {**learner.state_dict(), "buffer": learner.buffer.state_dict(), "extra": {}}
    if path.exists():
        os.replace(path, previous_checkpoint(path))
    save_state(state, path)


def add_episode(learner: Learner, steps: int, rng: np.random.Generator) -> None:
    n, dim = learner.n_agents, learner.obs_dim
    mask = np.ones((n, learner.n_actions), np.int8)
    for _ in range(steps):
        obs = rng.poisson(0.5, (n, dim)).astype(np.float32)
        learner.buffer.add(obs, rng.integers(0, 4, n), -rng.poisson(3.0, n) / 10, obs, np.zeros(n), mask)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--obs-dim", type=int, default=97)
    parser.add_argument("--agents", type=int, default=7)
    parser.add_argument("--buffer", type=int, default=100_000, help="transitions, all agents together")
    parser.add_argument("--steps", type=int, default=360, help="decisions per episode")
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args(argv)
    config = DQNConfig(buffer_size=args.buffer, batch_size=min(128, args.buffer), optimizer="adam")
    learner = Learner(args.obs_dim, 4, args.agents, config, seed=0)
    rng = np.random.default_rng(0)
    writers = {"inline": save_inline, "segments": save_checkpoint}
    total = dict.fromkeys(writers, 0)
    last = dict.fromkeys(writers, 0)
    seconds: dict[str, list[float]] = {name: [] for name in writers}
    with tempfile.TemporaryDirectory() as tmp:
        folders = {name: Path(tmp) / name for name in writers}
        for folder in folders.values():
            folder.mkdir()
        for _ in range(args.episodes):
            add_episode(learner, args.steps, rng)
            for name, write in writers.items():
                before, start = io_counters()["wchar"], time.perf_counter()
                write(learner, folders[name] / "model.pt")
                seconds[name].append(time.perf_counter() - start)
                last[name] = io_counters()["wchar"] - before
                total[name] += last[name]
        kept = {name: on_disk(folder) for name, folder in folders.items()}
        for name, folder in folders.items():  # like for like: both restore the same memory
            restored = Learner(args.obs_dim, 4, args.agents, config, seed=1)
            restored.load_state_dict(load_checkpoint(folder / "model.pt"))
            for key in (*ReplayBuffer.ARRAYS, "pos", "full", "added"):
                if not np.array_equal(getattr(restored.buffer, key), getattr(learner.buffer, key)):
                    raise SystemExit(f"{name}: the restored memory differs in {key!r}")
    print(
        f"learner: {args.agents} agents, obs_dim {args.obs_dim}, memory {args.buffer} transitions, "
        f"{args.episodes} episodes of {args.steps} decisions"
    )
    print(
        "| memory saved as | MB written, all episodes | MB written, last episode | MB on disk "
        "| save s (median) |"
    )
    print("|---|---|---|---|---|")
    for name in writers:
        print(
            f"| {name} | {total[name] / 1e6:.3f} | {last[name] / 1e6:.3f} | {kept[name] / 1e6:.3f} | "
            f"{statistics.median(seconds[name]):.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
