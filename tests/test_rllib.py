"""Ray RLlib trains on the env unchanged: ParallelPettingZooEnv, one shared policy, one iteration."""

from __future__ import annotations

import importlib.util

import pytest

import marl_tsc

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ray.rllib") is None, reason="ray[rllib] absent")


def _make(config: dict):
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(marl_tsc.parallel_env(**config))


def _train_one_iteration(config) -> None:
    """Build, train one iteration, stop; the one policy every junction shares was updated."""
    algo = config.build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 200
    assert "shared" in result["learners"]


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
    _train_one_iteration(config)


def test_rllib_ppo_with_action_masks_on_the_heterogeneous_network(ray_instance):
    """RLlib's action-masking RLModule reads the mask from the observation
    (MaskInObservations); on `mixed` the T-junctions have 3 or 4 of 8 actions, and the env
    refuses any other, so an iteration that completes sent none (RLlib's default module on the
    unwrapped env fails the same iteration: "action 5 for agent 'J0_1' is outside its action
    space [0, 1, 2]", checked by hand, 2026-12-14)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.rllib.examples.rl_modules.classes.action_masking_rlm import ActionMaskingTorchRLModule
    from ray.tune.registry import register_env

    from marl_tsc.wrappers import MaskInObservations

    register_env(
        "marl_tsc_masked", lambda cfg: ParallelPettingZooEnv(MaskInObservations(marl_tsc.parallel_env(**cfg)))
    )
    masking = MultiRLModuleSpec(
        rl_module_specs={"shared": RLModuleSpec(module_class=ActionMaskingTorchRLModule)}
    )
    config = (
        PPOConfig()
        # RLlib's env checker samples unmasked actions, which the env rightly refuses
        .environment(
            "marl_tsc_masked",
            env_config={"net": "mixed", "demand": "P1", "horizon": 200, "action_spaces": "padded"},
            disable_env_checking=True,
        )
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
        .rl_module(rl_module_spec=masking)
        .env_runners(num_env_runners=0)
        .training(train_batch_size=200, minibatch_size=50, num_epochs=1)
    )
    _train_one_iteration(config)
