"""One run per output folder: an advisory lock on ``FOLDER/.marl_tsc.lock``.

:func:`lock_folder` takes the lock before a command writes anything, and holds it until the
process exits (the operating system releases it then, however the process ends: a lock left by
a killed run is free at once, and the next run takes it over). The file names the process that
holds it, so a second run into the same folder is refused with a message that says who. A
process may lock the same folder again (a command called twice in one process, a test): the
lock is its own. Locks are ``fcntl.flock`` locks, so they hold between processes of one machine
and on local file systems; elsewhere (Windows) folders are not locked.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".marl_tsc.lock"

_held: dict[Path, int] = {}  # folder (resolved) -> the open descriptor holding its lock


class FolderInUse(OSError):
    """Another process is writing into the folder (an OSError, as the file system's errors are:
    every command line reports it as ``error: ...`` with exit status 2)."""


def lock_folder(folder: Path, argument: str = "--out") -> Path:
    """Create ``folder`` if needed and lock it for this process; :class:`FolderInUse` naming
    ``argument``, the folder and the process that holds it, when another process does."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = folder.resolve()
    if key in _held or fcntl is None:
        return folder
    path = key / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _describe_holder(fd)
        os.close(fd)
        raise FolderInUse(
            f"{argument} {folder} is in use by {holder}; wait for that run to end, stop it, or "
            "choose another folder"
        ) from None
    os.ftruncate(fd, 0)
    command = " ".join(sys.argv) or sys.executable
    os.write(fd, f"{os.getpid()}\n{time.strftime('%Y-%m-%d %H:%M:%S')}\n{command}\n".encode())
    _held[key] = fd
    return folder


F = TypeVar("F", bound=Callable[..., Any])


def releasing(fn: F) -> F:
    """Decorator: the folders that ``fn`` locks are released when it returns or raises, so a
    command called from a long-lived process (a notebook, a test session) does not keep its
    folder after it ends."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        before = set(_held)
        try:
            return fn(*args, **kwargs)
        finally:
            for folder in set(_held) - before:
                release_folder(folder)

    return wrapper  # type: ignore[return-value]


def release_folder(folder: Path) -> None:
    """Release this process's lock on ``folder`` (nothing when it holds none)."""
    fd = _held.pop(Path(folder).resolve(), None)
    if fd is not None:
        os.close(fd)


def _describe_holder(fd: int) -> str:
    """Who holds the lock, from what the holder wrote into the file."""
    try:
        pid, since, command = os.pread(fd, 4096, 0).decode(errors="replace").split("\n")[:3]
        alive = process_runs(int(pid))
    except (ValueError, OSError):
        return "another process"
    if alive:
        return f"process {pid} (`{command}`, since {since})"
    return (
        f"a process that run {pid} (`{command}`, since {since}) started: {pid} has ended, but a "
        "worker of it still holds the folder"
    )


def process_runs(pid: int) -> bool:
    """Whether a process ``pid`` exists (on POSIX; True elsewhere)."""
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, another user's
        return True
    return True
