"""Run independent tasks in parallel processes (one libsumo simulation per process).

One small interface, ``executor.run(fn, tasks)``, yields an :class:`Outcome` per task as each
finishes, so callers stream results to disk. Two backends:

- :class:`LocalPool` (the default, no extra dependency): a process pool of ``spawn``-ed workers,
  so no simulator or torch state is inherited from the parent. ``workers=1`` runs tasks in this
  process, one after the other.
- :class:`RayPool` (``pip install 'marl_tsc[ray]'``): the same tasks as Ray tasks with
  ``num_cpus=1`` (one task per worker process at a time, never threads), on a local Ray instance
  or a cluster (``address="auto"``, ``"host:port"`` or ``RAY_ADDRESS``).

Both retry a failed task ``retries`` times, then report it as failed (never drop it). ``fn`` and
the tasks must pickle: module-level functions and plain data.

A local worker exits within :data:`PARENT_POLL_S` seconds once the process that started its
pool is gone: a parent stopped by ``kill`` (SIGTERM) or ``kill -9`` cannot stop its pool, and
its workers used to finish their tasks alone, a training writing checkpoints that a restarted
run was training at the same time.
"""

from __future__ import annotations

import multiprocessing
import os
import re
import socket
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from marl_tsc.signals import keep_handlers

BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = "Ray is not installed: pip install 'marl_tsc[ray]' (or pip install ray)"
CONNECT_TIMEOUT_S = 5.0
PARENT_POLL_S = 1.0  # how often a local worker checks that its parent process still runs
ORPHAN_EXIT_CODE = 70  # a local worker's exit status when it stops because its parent is gone


class ExecutorError(RuntimeError):
    """An executor cannot be built (unknown backend, Ray missing, cluster unreachable)."""


@dataclass(frozen=True)
class Outcome:
    """One finished task: its ``result``, or the ``error`` message if it failed (after retries);
    ``attempts`` counts the tries."""

    task: Any
    result: Any = None
    error: str | None = None
    attempts: int = 1


class Executor(Protocol):
    """What evaluation, replication and sweeps need from a backend."""

    workers: int

    def run(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Outcome]: ...


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def _error(err: BaseException) -> str:
    """``"Type: message (raised at file.py:line in function)"``: where it was raised, so that an
    unexpected error from a worker (an IndexError deep in a library) can be found. A worker
    process's error carries its traceback as text (``__cause__``, concurrent.futures)."""
    where = _raised_at(err)
    return f"{type(err).__name__}: {err}" + (f" (raised at {where})" if where else "")


def _raised_at(err: BaseException) -> str | None:
    frames = traceback.extract_tb(err.__traceback__)
    remote = getattr(err.__cause__, "tb", None)  # concurrent.futures' _RemoteTraceback
    if isinstance(remote, str):
        found = re.findall(r'File "([^"]+)", line (\d+), in (\S+)', remote)
        if found:
            path, line, name = found[-1]
            return f"{Path(path).name}:{line} in {name}"
    if frames:
        last = frames[-1]
        return f"{Path(last.filename).name}:{last.lineno} in {last.name}"
    return None


def exit_with_parent(parent: int) -> None:
    """Pool initializer: start a daemon thread that ends this worker process (status
    :data:`ORPHAN_EXIT_CODE`) within :data:`PARENT_POLL_S` s of its parent ``parent`` (a pid)
    ending. Its own child processes (rollout actors, the fresh-simulator helper) see their pipe
    close and end too."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(ORPHAN_EXIT_CODE)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def check_count(name: str, value: Any, low: int) -> None:
    """ValueError naming ``name`` unless ``value`` is an int >= ``low`` (counts never default)."""
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value!r}")


class LocalPool:
    """Local process pool.

    Args:
        workers: number of processes (default: the number of CPU cores); 1 runs in-process.
        retries: further tries of a task that raised, or whose worker process died, before it is
            reported as failed. A worker's death breaks the whole pool; the tasks that were in
            flight then run again one at a time on a fresh pool, so only the task whose worker
            dies spends its retries. ``Outcome.attempts`` counts the runs a task was started.

    Workers end when this process ends, however it ends (:func:`exit_with_parent`).
    """

    def __init__(self, workers: int | None = None, retries: int = 1) -> None:
        workers = default_workers() if workers is None else workers
        check_count("workers", workers, 1)
        check_count("retries", retries, 0)
        self.workers = workers
        self.retries = retries

    def run(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Outcome]:
        """Yield an :class:`Outcome` per task as each finishes (order of completion)."""
        tasks = list(tasks)
        if self.workers == 1:
            for task in tasks:
                for attempt in range(1, self.retries + 2):
                    try:
                        yield Outcome(task, fn(task), attempts=attempt)
                        break
                    except Exception as err:
                        if attempt > self.retries:
                            yield Outcome(task, error=_error(err), attempts=attempt)
            return
        context = multiprocessing.get_context("spawn")
        # entries: (task, runs started so far, failures that are the task's own)
        queue = deque((task, 0, 0) for task in tasks)
        suspects: deque = deque()  # in flight when a worker died: rerun one at a time
        while queue or suspects:  # one pool, and a fresh one whenever a worker process dies
            with ProcessPoolExecutor(
                self.workers, context, initializer=exit_with_parent, initargs=(os.getpid(),)
            ) as pool:
                pending: dict[Future, tuple[Any, int, int]] = {}
                broken = False
                while not broken and (pending or queue or suspects):
                    if suspects and not pending:
                        task, runs, failures = suspects.popleft()
                        pending[pool.submit(fn, task)] = (task, runs + 1, failures)
                    elif not suspects:
                        _fill(pool, fn, queue, pending, 2 * self.workers)  # 2 tasks per worker
                    alone = len(pending) == 1
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        task, runs, failures = pending.pop(future)
                        error = future.exception()
                        if isinstance(error, BrokenProcessPool):
                            broken = True
                            if not alone:  # whose worker died is unknown: all are suspects
                                suspects.append((task, runs, failures))
                                continue
                        if error is None:
                            yield Outcome(task, future.result(), attempts=runs)
                        elif failures < self.retries:
                            queue.append((task, runs, failures + 1))
                        else:
                            yield Outcome(task, error=_error(error), attempts=runs)
                for future, (task, runs, failures) in pending.items():  # lost with the broken pool
                    if future.done() and not future.cancelled() and future.exception() is None:
                        yield Outcome(task, future.result(), attempts=runs)
                    else:
                        suspects.append((task, runs, failures))


def _fill(pool: ProcessPoolExecutor, fn: Callable, queue: deque, pending: dict, limit: int) -> None:
    """Submit queued (task, runs, failures) entries until ``limit`` are in flight."""
    while queue and len(pending) < limit:
        task, runs, failures = queue.popleft()
        pending[pool.submit(fn, task)] = (task, runs + 1, failures)


def check_reachable(address: str) -> None:
    """Fail within seconds, naming the address, when a ``host:port`` cannot be reached."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ExecutorError(f"Ray address {address!r} is not 'auto' or host:port")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as err:
        raise ExecutorError(
            f"cannot reach a Ray cluster at {address} within {CONNECT_TIMEOUT_S:g} s ({err}); "
            "start one with `ray start --head` or fix --address / RAY_ADDRESS"
        ) from err


def init_ray(address: str | None = None, workers: int | None = None) -> Any:
    """Connect to Ray (or start a local instance with ``workers`` CPUs); returns the module.

    An already initialised Ray (e.g. a test fixture's) is used as it is.
    """
    try:
        import ray
    except ImportError as err:
        raise ExecutorError(RAY_INSTALL_HINT) from err
    if ray.is_initialized():
        return ray
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is None:
        ray.init(num_cpus=workers or default_workers(), include_dashboard=False, log_to_driver=False)
        keep_handlers()  # ray.init replaced the command's SIGTERM handler
        return ray
    if address != "auto":
        check_reachable(address)
    try:
        ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise ExecutorError(f"cannot join the Ray cluster at {address!r}: {err}") from err
    keep_handlers()
    return ray


class RayPool:
    """Ray tasks, one CPU each: every task runs in a Ray worker process with its own simulation.

    Args:
        workers: CPUs of the local Ray instance started when none is running (default: cores);
            ignored when joining a cluster, whose CPUs decide the parallelism.
        address: ``"auto"``, ``"host:port"`` or None (``RAY_ADDRESS``, else a local instance).
        retries: further tries of a task that raised or whose worker died.
    """

    def __init__(self, workers: int | None = None, address: str | None = None, retries: int = 1) -> None:
        if workers is not None:
            check_count("workers", workers, 1)
        check_count("retries", retries, 0)
        self.ray = init_ray(address, workers)
        self.workers = int(self.ray.cluster_resources().get("CPU", workers or 1))
        self.retries = retries

    def run(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Outcome]:
        """Yield an :class:`Outcome` per task as each finishes (order of completion)."""
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=self.retries, retry_exceptions=True)(fn)
        pending = {remote.remote(task): task for task in tasks}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                task = pending.pop(ref)
                try:
                    yield Outcome(task, ray.get(ref))
                except Exception as err:  # the task's own error, after Ray's retries
                    cause = getattr(err, "cause", None) or err
                    yield Outcome(task, error=_error(cause), attempts=self.retries + 1)


def make_executor(
    backend: str = "local", workers: int | None = None, address: str | None = None, retries: int = 1
) -> LocalPool | RayPool:
    """The executor for ``backend`` (``"local"`` or ``"ray"``); ExecutorError naming the valid
    backends, or saying how to install Ray."""
    if backend == "local":
        if address is not None:
            raise ExecutorError("--address needs --backend ray")
        return LocalPool(workers, retries)
    if backend == "ray":
        return RayPool(workers, address, retries)
    raise ExecutorError(f"unknown backend {backend!r}; expected one of {list(BACKENDS)}")


def add_arguments(parser: Any) -> None:
    """The command-line options every parallel command takes: ``--workers``, ``--backend``,
    ``--address``."""
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPU cores)")
    parser.add_argument(
        "--backend", default="local", choices=BACKENDS, help="local process pool (default) or Ray"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster to join: auto or host:port (default: RAY_ADDRESS, else a local Ray)",
    )
