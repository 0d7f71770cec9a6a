"""Episodes run where libsumo has never simulated (marl_tsc.isolation), on the real SUMO."""

from __future__ import annotations

import dataclasses
import os
import signal
from pathlib import Path

import pytest

from marl_tsc import isolation, sim
from marl_tsc.dqn import DQNConfig
from marl_tsc.evaluation import episode_task, plan, validate
from marl_tsc.metrics import without_profile
from marl_tsc.sim import SimConfig, Simulation
from marl_tsc.training import TrainConfig, train

ROOT = Path(__file__).resolve().parent.parent
SINGLE = ROOT / "networks" / "single"


def _where(arg: int) -> tuple[int, int, int, str]:
    return arg, os.getpid(), sim.libsumo_starts(), os.getcwd()


def _fails(message: str) -> None:
    raise ValueError(message)


def _dies(_: object) -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _simulate_here() -> None:
    config = SimConfig(SINGLE / "single.net.xml", (SINGLE / "P1.rou.xml",), seed=1, lanes=())
    with Simulation(config) as simulation:
        simulation.advance(5)


def test_a_call_runs_elsewhere_in_a_process_that_never_simulated(tmp_path, monkeypatch):
    _simulate_here()  # this process has simulated now: the call must still get a fresh one
    assert sim.libsumo_starts() >= 1
    monkeypatch.chdir(tmp_path)
    value, pid, starts, folder = isolation.in_fresh_simulator(_where, 7)
    assert (value, starts, folder) == (7, 0, str(tmp_path))  # the caller's folder, no earlier run
    assert pid != os.getpid()


def test_errors_come_back_with_their_type_and_a_dead_child_is_named():
    with pytest.raises(ValueError, match="bad input"):
        isolation.in_fresh_simulator(_fails, "bad input")
    with pytest.raises(isolation.ChildProcessDied, match=r"_dies died without a result.*signal 9"):
        isolation.in_fresh_simulator(_dies, None)


def test_an_episode_task_does_not_simulate_in_its_worker():
    _simulate_here()
    before = sim.libsumo_starts()
    (task,) = plan("single", ["P1"], ["fixed"], runs=1, env_options={"horizon": 120})
    first, second = episode_task(task), episode_task(task)
    assert sim.libsumo_starts() == before  # the worker stays fresh for its next episode
    assert first["throughput"] > 0
    assert without_profile(first) == without_profile(second)


def _kills_the_helper(_: object) -> None:
    os.kill(os.getppid(), signal.SIGKILL)  # the forked child's parent: the helper


def test_a_dead_helper_is_named_and_replaced_by_the_next_call():
    _simulate_here()  # calls from here go through the helper
    with pytest.raises(
        isolation.ChildProcessDied, match=r"helper process that runs .*_kills_the_helper died"
    ):
        isolation.in_fresh_simulator(_kills_the_helper, None)
    assert isolation.in_fresh_simulator(_where, 3)[:3:2] == (3, 0)  # a new helper


def test_validation_episodes_run_outside_the_training_process():
    dqn = DQNConfig(batch_size=8, buffer_size=64)
    config = TrainConfig(
        episodes=2, seed=3, env_options={"horizon": 60}, dqn=dqn, validate_every=1, validation_runs=2
    )
    before = sim.libsumo_starts()
    in_process = train(dataclasses.replace(config, fresh_episodes=False), validate)
    assert sim.libsumo_starts() - before == 2  # the two training episodes; 4 validation runs elsewhere
    fresh = train(config, validate)  # the default: training episodes in fresh processes too
    assert sim.libsumo_starts() - before == 2
    assert [without_profile(r) for r in fresh.log] == [without_profile(r) for r in in_process.log]
