"""Parallel rollouts: K actor processes step envs for one learner; K = 1 equals the trainer.
Fresh episodes: every training episode simulates in a process that never simulated."""

from __future__ import annotations

import dataclasses
import sys
import types

import pytest
import torch

from marl_tsc import rollouts
from marl_tsc.dqn import DQNConfig
from marl_tsc.metrics import without_profile
from marl_tsc.pipeline import training_config
from marl_tsc.presets import load_preset
from marl_tsc.rollouts import ProcessEnv
from marl_tsc.training import TrainConfig, train
from tests.conftest import ABLATION_CITIES, NO_SCENARIOS, SCENARIOS


def _train(**extra) -> tuple[list[dict], dict]:
    config = TrainConfig(
        net="single",
        demand="P1",
        episodes=2,
        seed=5,
        env_options={"horizon": 200, "delta": 5},
        dqn=DQNConfig(optimizer="adam", learning_rate=1e-3, batch_size=16, gamma=0.99),
        **extra,
    )
    agent = train(config)
    # each env's seconds inside SUMO's step reach the log, from actor processes too
    assert all(0 < r["sumo_s"] < r["wall_s"] for r in agent.log)
    return [without_profile(r) for r in agent.log], agent.q.state_dict()


def _same(a: tuple[list[dict], dict], b: tuple[list[dict], dict]) -> bool:
    return a[0] == b[0] and all(torch.equal(a[1][k], b[1][k]) for k in a[1])


@pytest.fixture(scope="module")
def inline():
    return _train(fresh_episodes=False)


def test_fresh_episodes_match_the_in_process_trainer(inline):
    """The default (a new actor process every episode) trains exactly as this process does on
    a network libsumo repeats."""
    assert TrainConfig().fresh_episodes
    assert _same(_train(), inline)


def test_a_fresh_env_starts_a_new_process_every_episode():
    env = ProcessEnv({"net": "single", "demand": "P1", "horizon": 20}, fresh=True)
    try:
        pids = []
        for seed in (1, 2):
            env.reset_async(seed)
            env.wait()
            pids.append(env._process.pid)
        assert pids[0] != pids[1]
    finally:
        env.close()


def test_the_fork_server_preloads_what_children_need_but_not_the_main_module(monkeypatch):
    """Children re-run the main module: its imports should be loaded already, and the module
    itself not (runpy warns when a module it is about to run is found imported)."""
    main = types.ModuleType("__main__")
    main.__spec__ = types.SimpleNamespace(name="marl_tsc.benchmark")
    monkeypatch.setitem(sys.modules, "__main__", main)
    monkeypatch.setitem(sys.modules, "marl_tsc.benchmark", main)
    preload = rollouts._preload()
    assert {"libsumo", "torch", "marl_tsc.env", "marl_tsc.training"} <= set(preload)
    assert "marl_tsc.benchmark" not in preload


@pytest.mark.skipif(not SCENARIOS.is_dir(), reason=NO_SCENARIOS)
def test_a_city_training_repeats_itself(tmp_path):
    """On cologne1 libsumo does not repeat a simulation in a process that has simulated
    (marl_tsc.rollouts): trainings whose episodes ran one after another in one process parted
    from their second episode. With fresh episodes two trainings with one seed, here in one
    process, give one log."""
    preset = dataclasses.replace(load_preset(ABLATION_CITIES / "resco_unblock_id.toml"), validate_every=0)
    net = str(SCENARIOS / "cologne1" / "cologne1.sumocfg")
    logs = []
    for run in range(2):
        config = training_config(preset, net, None, 0, tmp_path / f"{run}.pt", episodes=3)
        logs.append([without_profile(r) for r in train(config).log])
    assert [r["delay"] for r in logs[0]] == [r["delay"] for r in logs[1]]
    assert logs[0] == logs[1]


def test_one_actor_process_matches_the_in_process_trainer(inline):
    assert _same(_train(actors=1, fresh_episodes=False), inline)


def test_overlapped_learning_changes_the_order_only():
    """overlap_learning draws each batch before the step's transitions are stored: other
    weights than the default order, the same traffic seeds, deterministic, and an actor
    process reproduces it exactly (the step runs there while the learner learns)."""
    overlapped = _train(overlap_learning=True)
    default = _train()
    assert not _same(overlapped, default)
    assert [r["episode"] for r in overlapped[0]] == [r["episode"] for r in default[0]]
    assert _same(_train(overlap_learning=True, actors=1), overlapped)


def test_one_ray_actor_matches_the_in_process_trainer(inline, ray_instance):
    assert _same(_train(actors=1, backend="ray"), inline)


def test_two_actors_run_every_episode_once():
    config = TrainConfig(
        net="single", demand="P1", episodes=3, seed=5, env_options={"horizon": 200}, actors=2
    )
    log = train(config).log
    assert sorted(r["episode"] for r in log) == [0, 1, 2]
    assert all(r["seconds"] == 200.0 for r in log)


def test_an_actor_reports_the_envs_error():
    env = ProcessEnv({"net": "nowhere"})
    try:
        env.reset_async(0)
        with pytest.raises(RuntimeError, match=r"actor process \d+: ValueError: unknown net 'nowhere'"):
            env.wait()
    finally:
        env.close()
