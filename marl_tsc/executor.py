"""Run independent tasks in parallel processes (one libsumo simulation per process).

:class:`LocalPool` is the default: a process pool of ``spawn``-ed workers, so no simulator or
torch state is inherited from the parent. With ``workers=1`` tasks run in this process, one after
the other. Results are yielded as tasks finish, so callers can stream them to disk.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Outcome:
    """One finished task: its ``result``, or the ``error`` message if it failed."""

    task: Any
    result: Any = None
    error: str | None = None


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


class LocalPool:
    """Local process pool.

    Args:
        workers: number of processes (default: the number of CPU cores); 1 runs in-process.
    """

    def __init__(self, workers: int | None = None) -> None:
        workers = default_workers() if workers is None else workers
        if not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an int >= 1, got {workers!r}")
        self.workers = workers

    def run(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Outcome]:
        """Yield an :class:`Outcome` per task as each finishes (order of completion)."""
        tasks = list(tasks)
        if self.workers == 1:
            for task in tasks:
                try:
                    yield Outcome(task, fn(task))
                except Exception as err:
                    yield Outcome(task, error=f"{type(err).__name__}: {err}")
            return
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=context) as pool:
            pending: dict[Future, Any] = {}
            queue = iter(tasks)
            for task in queue:  # keep at most 2 tasks per worker in flight
                pending[pool.submit(fn, task)] = task
                if len(pending) >= 2 * self.workers:
                    break
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    task = pending.pop(future)
                    error = future.exception()
                    if error is None:
                        yield Outcome(task, future.result())
                    else:
                        yield Outcome(task, error=f"{type(error).__name__}: {error}")
                    following = next(queue, None)
                    if following is not None:
                        pending[pool.submit(fn, following)] = following
