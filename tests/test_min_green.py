"""Env option ``min_green``: after a change an agent keeps its phase until it has shown that many
seconds of green. Its action mask holds only the current phase meanwhile, for every controller;
the phase the episode starts with is free. Real SUMO episodes on a generated 2x2 grid."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import marl_tsc
from marl_tsc import evaluation
from marl_tsc.controllers import make_controller
from marl_tsc.dqn import DQNConfig
from marl_tsc.episode import run_episode
from marl_tsc.training import TrainConfig, train

FAST = {"timing": "fixed_step", "delta": 5, "yellow": 2, "horizon": 300}  # RESCO's arterial steps


def _random_episode(env, seed: int = 0) -> list[tuple[dict, dict, dict]]:
    """Random actions within each step's masks; returns (infos before, actions, infos after)."""
    rng = np.random.default_rng(seed)
    _, infos = env.reset(seed=seed)
    steps = []
    while env.agents:
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        _, _, _, _, after = env.step(actions)
        steps.append((infos, actions, after))
        infos = after
    return steps


def test_a_changed_phase_is_held_until_it_has_shown_min_green_seconds():
    env = marl_tsc.parallel_env("grid2x2", seed=0, min_green=5.0, **FAST)
    steps = _random_episode(env)
    held = changes = 0
    for before, actions, after in steps:
        for agent, action in actions.items():
            if action != before[agent]["phase"]:
                changes += 1
                if agent in after:  # 5-s step, 2-s yellow: 3 s of green shown, under 5 s
                    mask = after[agent]["action_mask"]
                    assert mask.tolist() == [int(p == action) for p in range(len(mask))]
                    held += 1
    assert changes > 20 and held > 20
    # a held step is followed by a free one: 3 + 5 = 8 s of green >= 5 s
    for (before, _, _), (after, _, _) in itertools.pairwise(steps):
        for agent in before:
            if before[agent]["action_mask"].sum() == 1 and agent in after:
                assert after[agent]["action_mask"].sum() > 1
    first = steps[0][0]
    assert all(info["action_mask"].sum() > 1 for info in first.values()), "the starting phase is free"


def test_min_green_never_binds_at_ten_second_steps_without_all_red():
    env = marl_tsc.parallel_env("grid2x2", seed=0, min_green=5.0, **{**FAST, "delta": 10, "yellow": 3})
    steps = _random_episode(env)
    assert all(info["action_mask"].sum() > 1 for infos, _, _ in steps for info in infos.values())


def test_an_action_the_minimum_green_forbids_is_named():
    env = marl_tsc.parallel_env("grid2x2", seed=0, min_green=5.0, **FAST)
    _, infos = env.reset(seed=0)
    actions = {a: 1 - infos[a]["phase"] for a in env.agents}  # every agent changes
    _, _, _, _, infos = env.step(actions)
    agent = env.agents[0]
    other = {a: infos[a]["phase"] for a in env.agents} | {agent: 1 - infos[agent]["phase"]}
    with pytest.raises(ValueError, match=rf"{agent}.*min_green=5.0 s"):
        env.step(other)
    env.close()


@pytest.mark.parametrize("value", [-1.0, True, "5"])
def test_min_green_must_be_seconds(value):
    with pytest.raises(ValueError, match="min_green"):
        marl_tsc.parallel_env("grid2x2", min_green=value)


@pytest.mark.parametrize("name", ["max_pressure", "max_wave", "lqf", "random"])
def test_rule_controllers_keep_to_the_minimum_green(name):
    """Every controller gets the same rule: a rule controller's pick is made among the phases
    the mask allows, so a whole episode runs (an action outside the mask would raise)."""
    env = marl_tsc.parallel_env("grid2x2", seed=0, min_green=5.0, **FAST)
    held = []
    metrics = run_episode(
        env,
        make_controller(name),
        seed=3,
        on_step=lambda e, infos: held.extend(i["action_mask"].sum() == 1 for i in infos.values()),
    )
    assert metrics["seconds"] == 300 and any(held), "some decisions were held"


def test_a_model_trained_under_a_minimum_green_brings_it_to_evaluation(tmp_path):
    """Training explores and bootstraps within the held masks (an action outside them would
    raise); the checkpoint records min_green, so its evaluation env holds phases alike."""
    options = {**FAST, "horizon": 100, "observation": "queue_phase", "min_green": 5.0}
    checkpoint = tmp_path / "m.pt"
    dqn = DQNConfig(batch_size=8, buffer_size=64)
    train(TrainConfig(net="grid2x2", episodes=1, env_options=options, dqn=dqn, checkpoint=checkpoint))
    given = {k: v for k, v in options.items() if k != "min_green"}
    (task,) = evaluation.plan(
        "grid2x2",
        ["P1"],
        ["dqn"],
        runs=1,
        env_options=given,
        controller_options={"dqn": {"checkpoint": str(checkpoint)}},
    )
    assert task.env_options["min_green"] == 5.0
    assert evaluation.episode_task(task)["throughput"] > 0
