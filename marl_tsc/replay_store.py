"""Replay memory on disk as append-only segments, so that a checkpoint writes what changed.

A training checkpoint ``NAME.pt`` keeps its replay memory in the folder ``NAME.replay`` beside
it. Each checkpoint adds one segment: the decision steps stored since the one before, at most
the buffer's slots. A segment is the file ``FIRST-END.pt`` (zero-padded decision-step numbers),
a ``torch.save`` dict of tensors shaped (END - FIRST, n_agents, ...), one per
:attr:`marl_tsc.dqn.ReplayBuffer.ARRAYS`; step ``i`` lives in slot ``i % slots``.

The checkpoint lists the segments that still hold a live step (:func:`live_segments`), oldest
first; loading writes them into an empty buffer in that order. Order of the writes, each one
atomic with fsync (:func:`marl_tsc.files.atomic_write`): the new segment, then the checkpoint
that lists it, then the removal of segments that neither it nor the previous checkpoint (the
fallback of :func:`marl_tsc.learner.load_resumable`) lists. A ``kill -9`` at any point leaves
a checkpoint whose segments are all on disk.

On a grid2x2 training of the ``city`` preset a checkpoint wrote 32.5 MB each episode with the
memory inline; with segments it writes one episode's steps (docs/BENCHMARKS.md, "Bytes
written by checkpoints").
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import torch

from marl_tsc.files import atomic_write

SEGMENT = re.compile(r"^(\d+)-(\d+)\.pt$")


def replay_folder_name(checkpoint: Path) -> str:
    """The replay folder's name for a training checkpoint: ``model.pt`` -> ``model.replay``."""
    return f"{Path(checkpoint).stem}.replay"


def segment_name(first: int, end: int) -> str:
    """The file of decision steps ``[first, end)``: ``000000000-000000360.pt``."""
    return f"{first:09d}-{end:09d}.pt"


def segment_range(name: str) -> tuple[int, int]:
    """``(first, end)`` of a segment file's name; ValueError for a name that is not one."""
    match = SEGMENT.match(name)
    if match is None:
        raise ValueError(f"{name!r} is not a replay segment (FIRST-END.pt)")
    return int(match[1]), int(match[2])


def live_segments(names: list[str], added: int, slots: int) -> list[str]:
    """The segments (oldest first) that still hold one of the last ``slots`` decision steps of
    ``added``: the others were overwritten in the ring."""
    oldest = added - slots
    return [name for name in names if segment_range(name)[1] > oldest]


def write_segment(folder: Path, first: int, end: int, arrays: dict[str, torch.Tensor]) -> str:
    """Write decision steps ``[first, end)`` to ``folder``; returns the segment's name."""
    name = segment_name(first, end)
    atomic_write(Path(folder) / name, lambda tmp: torch.save(arrays, tmp))
    return name


def read_segment(folder: Path, name: str) -> tuple[int, dict[str, Any]]:
    """``(first, arrays)`` of one segment. ValueError naming the file when it is missing,
    unreadable or not as long as its name says."""
    path = Path(folder) / name
    first, end = segment_range(name)
    if not path.is_file():
        raise ValueError(f"replay segment {path} is missing")
    try:
        arrays = torch.load(path, map_location="cpu", weights_only=True)
    except OSError as err:
        raise OSError(err.errno, f"cannot read replay segment {path}: {err.strerror or err}") from err
    except Exception as err:
        raise ValueError(
            f"replay segment {path} is truncated or not marl_tsc's ({type(err).__name__})"
        ) from err
    if not isinstance(arrays, dict) or "actions" not in arrays or len(arrays["actions"]) != end - first:
        raise ValueError(f"replay segment {path} does not hold decision steps {first} to {end}")
    return first, arrays


def remove_unlisted(folder: Path, keep: set[str]) -> list[str]:
    """Delete the segments of ``folder`` that are not in ``keep``; returns their names. Files
    that are not segments (an atomic write's temporary, say) stay."""
    folder = Path(folder)
    removed = []
    for path in sorted(folder.glob("*.pt")) if folder.is_dir() else []:
        if SEGMENT.match(path.name) and path.name not in keep:
            path.unlink(missing_ok=True)
            removed.append(path.name)
    return removed
