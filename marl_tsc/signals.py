"""Clean stops: SIGTERM, SIGHUP and SIGINT end a command and every process it started.

A command line's pool workers end by themselves within a second of their parent's death
(:func:`marl_tsc.executor.exit_with_parent`), but processes forked below them (an evaluation
episode in a fresh simulator, a rollout actor) carry no such watch and ran to the end of their
episode. :func:`stop_on_signals` makes the three signals kill the command's whole tree of
descendants at once (SIGKILL: every result file is written atomically, so no file is left
half-written), then exit with status 128 + the signal's number. What finished is on disk, and
the same command resumes from it, as after any interruption. On a Ray cluster the command
joined, its tasks run outside the tree: Ray ends them when their driver, the command, has
ended (tested). ``ray.init`` installs a SIGTERM handler of its own, so :mod:`marl_tsc.executor`
installs these again after it (:func:`keep_handlers`).

Linux only (the tree is read from ``/proc``); elsewhere the signals keep their defaults.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

STOP_SIGNALS = ("SIGTERM", "SIGHUP", "SIGINT")


def descendants(pid: int) -> list[int]:
    """Every live process below ``pid``, children before their own children (read from
    ``/proc``; empty where there is none)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # ended while we read
            continue
        fields = text.rsplit(")", 1)[-1].split()  # after the command name, which may hold spaces
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, frontier = [], [pid]
    while frontier:
        below = [c for p in frontier for c in children.get(p, ())]
        found += below
        frontier = below
    return found


def _stop(signum: int, frame: object) -> None:
    del frame
    for pid in descendants(os.getpid()):
        with contextlib.suppress(ProcessLookupError, PermissionError):  # ended meanwhile
            os.kill(pid, signal.SIGKILL)
    name = signal.Signals(signum).name
    print(
        f"\nstopped by {name}: every worker ended; what finished is kept, and the same command "
        "resumes from it",
        file=sys.stderr,
        flush=True,
    )
    os._exit(128 + signum)


_installed = False


def stop_on_signals() -> None:
    """Install the handler of the module docstring for SIGTERM, SIGHUP and SIGINT (in the main
    thread of a command line; nothing on a system without ``/proc``)."""
    global _installed
    if not Path("/proc/self/stat").is_file():
        return
    for name in STOP_SIGNALS:
        signal.signal(getattr(signal, name), _stop)
    _installed = True


def keep_handlers() -> None:
    """Install the handlers again where :func:`stop_on_signals` had: a library that sets its own
    (``ray.init`` sets a SIGTERM handler that exits at once) must not replace them."""
    if _installed:
        stop_on_signals()


def as_command(main: Callable[[], int]) -> int:
    """Run a command line's ``main`` with :func:`stop_on_signals` installed: what
    ``python -m marl_tsc.X`` and ``marl-tsc X`` run."""
    stop_on_signals()
    return main()
