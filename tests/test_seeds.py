"""Seed ranges never overlap; presets load and train."""

from __future__ import annotations

from dataclasses import replace

import pytest

from marl_tsc import seeds
from marl_tsc.presets import available, load_preset
from marl_tsc.training import TrainConfig, train


def test_validation_evaluation_and_training_seeds_never_overlap():
    evaluation = {seeds.evaluation_seed(r) for r in range(seeds.MAX_RUNS)}
    validation = {seeds.validation_seed(r) for r in range(seeds.MAX_RUNS)}
    training = {seeds.training_seed(s, e) for s in range(20) for e in range(0, seeds.MAX_EPISODES, 7)}
    assert not evaluation & validation
    assert not evaluation & training and not validation & training
    assert min(training) > max(validation)


def test_seed_arguments_out_of_range_are_refused():
    with pytest.raises(ValueError, match="evaluation run"):
        seeds.evaluation_seed(seeds.MAX_RUNS)
    with pytest.raises(ValueError, match="episode"):
        seeds.training_seed(0, seeds.MAX_EPISODES)


@pytest.mark.parametrize("name", available())
def test_every_preset_loads_and_trains_a_few_short_episodes(name, tmp_path):
    preset = load_preset(name)
    config = TrainConfig(
        episodes=2,
        seed=1,
        env_options={**preset.env, "horizon": 120},
        dqn=replace(preset.dqn, batch_size=8),
        checkpoint=tmp_path / "m.pt",
    )
    agent = train(config)
    assert agent.episode == 2 and agent.updates > 0
    assert agent.log[-1]["seconds"] == 120
