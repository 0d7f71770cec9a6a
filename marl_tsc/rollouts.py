"""Environments for the trainer, in this process or in actor processes.

The trainer (:func:`marl_tsc.training.train`) drives K environments through one small interface:
``reset_async(seed)`` / ``step_async(actions)`` start work, ``wait()`` returns its result (what
``env.reset`` / ``env.step`` return). Sending to every actor before waiting on any lets K
simulations run at once while the learner does one batched forward pass for all K x N agents.

| class | where the simulation runs | made by ``make_envs`` |
|---|---|---|
| :class:`ProcessEnv`, fresh | a new process per episode (fork server) | ``fresh=True`` (training default) |
| :class:`InlineEnv` | this process | ``actors=0, fresh=False`` |
| :class:`ProcessEnv` | a spawned actor process, one per env | ``actors=K, fresh=False`` |
| :class:`RayEnv` | a Ray actor (``num_cpus=1``), one per env | ``actors=K, backend="ray"`` |

Every actor holds one libsumo simulation (one per process, as libsumo requires). Weights never
travel: actions are chosen by the learner, so every actor always acts with the current network.

Why fresh processes: libsumo does not always repeat a simulation it has run before in the same
process. On cologne1, the same scenario with the same ``--seed`` started again and again in one
process gives, from the second or third run on, one of two trip records, and which one differs
from process to process (``experiments/libsumo_repeatability.py``; a fresh process always gives
the first). A trainer that ran its episodes one after another in one process therefore did not
repeat itself: two trainings of cologne1 with one seed, in one process or in two, parted from
their second episode on. With ``fresh=True`` every episode simulates in a process that never
simulated before, forked from a fork server that never simulates (about 0.05 s to start an
episode's process, and a pipe round trip of about 0.4 ms per decision step: 0.2 s on a 1.4-s
cologne1 episode), so one seed gives one training wherever and however often it runs (as
:mod:`marl_tsc.isolation` does for evaluation episodes).

After each ``wait()``, ``sumo_seconds`` is the env's
:attr:`~marl_tsc.env.TrafficSignalEnv.sumo_seconds` (wall seconds inside SUMO's step: a profile
that travels beside the results, never in them, so identical runs return identical results).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import sys
from typing import Any

from marl_tsc.env import TrafficSignalEnv
from marl_tsc.executor import init_ray


class InlineEnv:
    """An env in this process behind the async interface (work happens in ``*_async``)."""

    def __init__(self, env_kwargs: dict[str, Any]) -> None:
        self.env = TrafficSignalEnv(**env_kwargs)
        self._result: Any = None

    def reset_async(self, seed: int) -> None:
        self._result = self.env.reset(seed=seed)

    def step_async(self, actions: dict[str, int]) -> None:
        self._result = self.env.step(actions)

    def wait(self) -> Any:
        result, self._result = self._result, None
        return result

    @property
    def sumo_seconds(self) -> float:
        return self.env.sumo_seconds

    def close(self) -> None:
        self.env.close()


def _serve(conn: Any, env_kwargs: dict[str, Any]) -> None:
    """Actor process: one env, commands from the learner until "close"; errors go back."""
    env, broken = None, None
    try:
        env = TrafficSignalEnv(**env_kwargs)
    except Exception as err:
        broken = f"{type(err).__name__}: {err}"
    try:
        while True:
            command, argument = conn.recv()
            if command == "close":
                break
            if broken is not None:
                conn.send(("error", broken, 0.0))
                continue
            try:
                result = env.reset(seed=argument) if command == "reset" else env.step(argument)
                conn.send(("ok", result, env.sumo_seconds))
            except Exception as err:
                conn.send(("error", f"{type(err).__name__}: {err}", 0.0))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        if env is not None:
            env.close()
        conn.close()


def fresh_context() -> Any:
    """The multiprocessing context whose processes start where libsumo never simulated: on
    Linux and macOS forked by the fork server (a process that never simulates), elsewhere
    spawned.

    Every child re-runs the program's main module, as multiprocessing does; that costs the
    main module's imports (torch alone about 0.9 s) unless the fork server holds them, so it
    imports libsumo, torch and every marl_tsc module this process has imported (not the main
    module itself: a module found imported before it is re-run draws a warning from runpy)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(_preload())  # no effect once the fork server runs
    return context


def _preload() -> list[str]:
    main = getattr(getattr(sys.modules.get("__main__"), "__spec__", None), "name", None)
    ours = sorted(m for m in sys.modules if m.split(".")[0] == "marl_tsc" and m != main)
    return ["libsumo", "torch", *ours]


class ProcessEnv:
    """An env in an actor process, driven over a pipe. ``fresh``: a new actor process for
    every episode, from :func:`fresh_context`, so that every episode simulates where libsumo
    never ran (the module docstring says why); otherwise one spawned actor for every episode."""

    def __init__(self, env_kwargs: dict[str, Any], fresh: bool = False) -> None:
        self._env_kwargs = env_kwargs
        self._fresh = fresh
        self._context = fresh_context() if fresh else multiprocessing.get_context("spawn")
        self._episodes = 0
        self.sumo_seconds = 0.0
        self._start()

    def _start(self) -> None:
        self._conn, child = self._context.Pipe()
        self._process = self._context.Process(target=_serve, args=(child, self._env_kwargs), daemon=True)
        self._process.start()
        child.close()

    def reset_async(self, seed: int) -> None:
        if self._fresh and self._episodes:
            self.close()
            self._start()
        self._episodes += 1
        self._conn.send(("reset", seed))

    def step_async(self, actions: dict[str, int]) -> None:
        self._conn.send(("step", actions))

    def wait(self) -> Any:
        try:
            status, result, self.sumo_seconds = self._conn.recv()
        except (EOFError, OSError) as err:
            raise RuntimeError(f"actor process {self._process.pid} died ({err})") from err
        if status == "error":
            raise RuntimeError(f"actor process {self._process.pid}: {result}")
        return result

    def close(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self._conn.send(("close", None))
        self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.kill()
        self._conn.close()


class _EnvServer:
    """The Ray actor class: one env per actor."""

    def __init__(self, env_kwargs: dict[str, Any]) -> None:
        self.env = TrafficSignalEnv(**env_kwargs)

    def reset(self, seed: int) -> tuple[Any, float]:
        return self.env.reset(seed=seed), self.env.sumo_seconds

    def step(self, actions: dict[str, int]) -> tuple[Any, float]:
        return self.env.step(actions), self.env.sumo_seconds

    def close(self) -> None:
        self.env.close()


class RayEnv:
    """An env in a Ray actor with one CPU (a process of its own; no threaded or async actor)."""

    def __init__(self, env_kwargs: dict[str, Any], ray: Any) -> None:
        self.ray = ray
        self.actor = ray.remote(num_cpus=1)(_EnvServer).remote(env_kwargs)
        self._ref: Any = None
        self.sumo_seconds = 0.0

    def reset_async(self, seed: int) -> None:
        self._ref = self.actor.reset.remote(seed)

    def step_async(self, actions: dict[str, int]) -> None:
        self._ref = self.actor.step.remote(actions)

    def wait(self) -> Any:
        ref, self._ref = self._ref, None
        result, self.sumo_seconds = self.ray.get(ref)
        return result

    def close(self) -> None:
        try:
            self.ray.get(self.actor.close.remote())
        finally:
            self.ray.kill(self.actor)


def make_envs(
    env_kwargs: dict[str, Any],
    actors: int = 0,
    backend: str = "local",
    address: str | None = None,
    fresh: bool = False,
) -> list[Any]:
    """``actors=0``: one env, in this process (:class:`InlineEnv`) or, with ``fresh``, in a
    new process every episode; ``actors=K``: K actor envs on ``backend``, each a new process
    every episode with ``fresh`` and ``backend="local"`` (Ray actors live for every episode)."""
    if not isinstance(actors, int) or isinstance(actors, bool) or actors < 0:
        raise ValueError(f"actors must be an int >= 0, got {actors!r}")
    if actors == 0:
        return [ProcessEnv(env_kwargs, fresh=True) if fresh else InlineEnv(env_kwargs)]
    if backend == "local":
        return [ProcessEnv(env_kwargs, fresh) for _ in range(actors)]
    if backend == "ray":
        ray = init_ray(address, actors + 1)
        return [RayEnv(env_kwargs, ray) for _ in range(actors)]
    raise ValueError(f"unknown backend {backend!r}; expected 'local' or 'ray'")
