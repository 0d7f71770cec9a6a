"""Run a function in a process whose libsumo has never run a simulation.

Why: one SUMO seed gives one simulation in a fresh process, but not always in a process that has
already run simulations. On cologne1, the same scenario with the same ``--seed`` started again and
again in one libsumo process gives one of two trip records from the second or third run on
(``experiments/libsumo_repeatability.py``); which one depends on what the process did before,
while every fresh process gives the first. So an evaluation episode's numbers depended on which
episodes happened to share its worker. :func:`in_fresh_simulator` removes that dependence; every
evaluation episode (:func:`marl_tsc.evaluation.episode_task`) and every validation episode of
model selection (:func:`marl_tsc.evaluation.validate`) runs through it. Training episodes,
which the learner steps, get the same from :mod:`marl_tsc.rollouts` (a new actor process per
episode, ``TrainConfig.fresh_episodes``), so a training repeats exactly too, resumed or not.

How: on Linux, a process whose libsumo never started a simulation (:func:`marl_tsc.sim.libsumo_starts`
is 0) forks a child for the call: the child starts its simulation as a fresh process would (the
parent's Python state, controllers and loaded models included, comes with the fork, copy-on-write;
a fork costs about 7 ms here) and sends the result, or the exception it raised, back through a
pipe. Children forked from a process that had itself simulated were not fresh (measured: they
repeat that process's later runs), so a process that has simulated (a training process validating
its learner, a test session) spawns, once, a daemonic helper process that never simulates and
forks a child per call for it (about 3 s for the helper's imports, then milliseconds per call).
Elsewhere (no ``fork``: Windows, macOS) every call spawns a fresh process.

``fn`` and ``arg`` must pickle (module-level functions and plain data) when they go to a helper
or a spawned process; the result and any exception must pickle always.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.connection import Connection
from typing import Any, TypeVar

from marl_tsc.sim import libsumo_starts, load_libsumo

T = TypeVar("T")
CAN_FORK = sys.platform.startswith("linux") and hasattr(os, "fork")

_helper: _Helper | None = None  # spawned on first need by a process that has simulated


class ChildProcessDied(RuntimeError):
    """The child process running the call ended without a result (killed, or out of memory)."""


def in_fresh_simulator(fn: Callable[[Any], T], arg: Any) -> T:
    """``fn(arg)``, run where libsumo has never run a simulation; its result, or its exception
    raised here. See the module docstring for how."""
    global _helper
    if not CAN_FORK:
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
            return pool.submit(fn, arg).result()
    if libsumo_starts() == 0:
        return _in_forked_child(fn, arg)
    if _helper is None or not _helper.usable():
        _helper = _Helper()
    return _helper.call(fn, arg)


class _Helper:
    """A spawned process that never simulates: it forks a child for every call sent to it.
    Daemonic, so it ends with the process that started it."""

    def __init__(self) -> None:
        context = multiprocessing.get_context("spawn")
        self._connection, theirs = context.Pipe()
        self._process = context.Process(target=_serve, args=(theirs,), daemon=True, name="fresh-simulator")
        self._process.start()
        theirs.close()
        self._broken = False

    def usable(self) -> bool:
        return not self._broken and self._process.is_alive()

    def call(self, fn: Callable[[Any], T], arg: Any) -> T:
        try:
            self._connection.send((fn, arg, os.getcwd()))
            ok, value = self._connection.recv()
        except (EOFError, ConnectionError) as err:
            self._broken = True  # the next call starts a new helper
            self._process.kill()
            raise ChildProcessDied(
                f"the helper process that runs {_name(fn)} died (its error is printed above; a "
                "script whose top level starts simulations needs `if __name__ == '__main__':`)"
            ) from err
        if ok:
            return value
        raise value


def _serve(connection: Connection) -> None:
    """The helper's loop: one forked child per (fn, arg, working folder) received."""
    while True:
        try:
            fn, arg, folder = connection.recv()
        except EOFError:  # the process that started the helper has gone
            return
        try:
            reply = (True, _in_forked_child(_in_folder, (fn, arg, folder), _name(fn)))
        except BaseException as err:  # the call's own error (or ChildProcessDied): sent back
            reply = (False, err)
        connection.send_bytes(_pickled(reply))


def _in_folder(job: tuple[Callable[[Any], T], Any, str]) -> T:
    """``fn(arg)`` in the caller's working folder (the helper was started in an earlier one)."""
    fn, arg, folder = job
    os.chdir(folder)
    return fn(arg)


def _pickled(reply: tuple[bool, Any]) -> bytes:
    """``reply`` pickled; an exception that does not pickle goes as a RuntimeError with its text."""
    try:
        return pickle.dumps(reply)
    except Exception:
        ok, value = reply
        if ok:
            raise
        return pickle.dumps((False, RuntimeError("".join(traceback.format_exception(value)))))


def _in_forked_child(fn: Callable[[Any], T], arg: Any, label: str = "") -> T:
    load_libsumo()  # once here, not in every child (about 0.15 s each)
    read_end, write_end = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(read_end)
        try:
            try:
                payload = _pickled((True, fn(arg)))
            except BaseException as err:  # every error, KeyboardInterrupt too, goes back
                payload = _pickled((False, err))
            with os.fdopen(write_end, "wb") as pipe:
                pipe.write(payload)
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(0)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        payload = pipe.read()
    _, status = os.waitpid(pid, 0)
    if not payload:
        raise ChildProcessDied(
            f"the process running {label or _name(fn)} died without a result ({_status(status)})"
        )
    ok, value = pickle.loads(payload)
    if ok:
        return value
    raise value


def _name(fn: Callable) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def _status(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit status {os.waitstatus_to_exitcode(status)}"
