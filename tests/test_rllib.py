"""Ray RLlib trains on the env unchanged: ParallelPettingZooEnv, one shared policy, one iteration."""

from __future__ import annotations

import importlib.util

import pytest

import marl_tsc

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ray.rllib") is None, reason="ray[rllib] absent")


def _make(config: dict):
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(marl_tsc.parallel_env(**config))


def test_rllib_ppo_trains_one_iteration_with_a_shared_policy(ray_instance):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    register_env("marl_tsc", _make)
    config = (
        PPOConfig()
        .environment("marl_tsc", env_config={"net": "grid2x2", "demand": "P1", "horizon": 200})
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
        .env_runners(num_env_runners=0)  # the env lives in this process: one libsumo simulation
        .training(train_batch_size=200, minibatch_size=50, num_epochs=1)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 200
    assert "shared" in result["learners"]  # the one policy all four junctions share was updated
