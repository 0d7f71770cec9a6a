"""Many agents on generated networks: API, observations, shared DQN, the run command."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test

from marl_tsc import run as run_cli
from marl_tsc.controllers import ControllerError, make_controller
from marl_tsc.dqn import AgentLinear, DQNConfig
from marl_tsc.episode import run_episode
from marl_tsc.evaluation import validate
from marl_tsc.scenario import resolve
from marl_tsc.topology import read_network
from marl_tsc.training import TrainConfig, train


def test_parallel_api_test_on_grid2x2(make_env):
    env = make_env(net="grid2x2", demand="P1", horizon=200)
    assert env.possible_agents == ["J0_0", "J0_1", "J1_0", "J1_1"]
    parallel_api_test(env, num_cycles=60)


def test_each_agent_sees_its_own_lanes_and_the_global_state(make_env):
    env = make_env(net="grid2x2", demand="P3", horizon=300)
    env.reset(seed=1)
    while env.agents:
        obs, *_ = env.step(dict.fromkeys(env.agents, 0))
        if not env.agents:
            break
        api = env.simulation.api
        for agent in env.possible_agents:
            lanes = env.network.junctions[agent].incoming_lanes
            assert obs[agent].tolist() == [api.lane.getLastStepHaltingNumber(lane) for lane in lanes]
        state = env.state()
        assert state.shape == (len(env.layout.lanes),)
        assert state[: env.layout.n_incoming].sum() == sum(o.sum() for o in obs.values())


@pytest.mark.parametrize(("observation", "width"), [("queue_id", 12 + 4), ("queue_neighbours", 12 + 4)])
def test_optional_features(make_env, observation, width):
    env = make_env(net="grid2x2", demand="P1", horizon=200, observation=observation)
    assert env.observation_space("J0_0").shape == (width,)
    obs, _ = env.reset(seed=0)
    for _ in range(8):
        obs, *_ = env.step(dict.fromkeys(env.agents, 1))
    if observation == "queue_id":
        assert [int(np.argmax(obs[a][12:])) for a in env.possible_agents] == [0, 1, 2, 3]
    else:
        # J0_0's east neighbour is J0_1 and its south neighbour J1_0 (N, E, S, W order)
        totals = {a: obs[a][:12].sum() for a in env.possible_agents}
        assert obs["J0_0"][12:].tolist() == [0.0, totals["J0_1"], totals["J1_0"], 0.0]


def test_junction_id_option_appends_the_agents_one_hot_to_any_observation(make_env):
    def after_eight_steps(**extra):
        env = make_env(net="grid2x2", demand="P1", horizon=200, observation="queue_moving_phase", **extra)
        obs, _ = env.reset(seed=0)
        for _ in range(8):
            obs, *_ = env.step(dict.fromkeys(env.agents, 1))
        env.close()
        return env, obs

    plain, before = after_eight_steps()
    tagged, obs = after_eight_steps(junction_id=True)
    width = plain.observation_space("J0_0").shape[0]
    assert tagged.observation_space("J0_0").shape == (width + 4,)
    for row, agent in enumerate(tagged.possible_agents):
        assert obs[agent][:width].tolist() == before[agent].tolist()  # same traffic, same seed
        assert obs[agent][width:].tolist() == np.eye(4)[row].tolist()
    with pytest.raises(TypeError, match="junction_id"):
        make_env(net="grid2x2", demand="P1", junction_id="yes")


def test_pressure_reward_and_outgoing_observation_read_the_outgoing_lanes(make_env):
    env = make_env(
        net="arterial3", demand="P1", horizon=400, reward="pressure", observation="queue_moving_out_phase"
    )
    lanes, out = env.layout.max_lanes, env.layout.out_index.shape[1]
    assert env.observation_space(env.possible_agents[1]).shape == (
        2 * lanes + out + env.layout.max_actions + 1,
    )
    env.reset(seed=1)
    api, seen = env.simulation.api, 0
    junctions = env.network.junctions

    def halting(lanes):
        return [api.lane.getLastStepHaltingNumber(lane) for lane in lanes]

    while env.agents:
        # every light holds one phase: the other approaches queue back onto the neighbours' exits
        obs, rewards, *_ = env.step({a: 0 for a in env.agents})
        if not env.agents:
            break
        for agent in env.possible_agents:
            outgoing = halting(junctions[agent].outgoing_lanes)
            assert rewards[agent] == sum(outgoing) - sum(halting(junctions[agent].incoming_lanes))
            shown = obs[agent][2 * lanes : 2 * lanes + out]
            assert shown.tolist() == outgoing + [0.0] * (out - len(outgoing))
            seen += sum(outgoing) > 0
    assert seen > 3, "some outgoing lane must hold a queue for the test to mean anything"


def test_independent_dqn_trains_one_network_per_agent_and_evaluates(tmp_path, make_env):
    agent = _train_grid2x2(tmp_path, 200, validate_every=1, independent=True)
    assert agent.updates > 0
    assert isinstance(agent.log[0]["validation_queue"], float)  # validated with the per-agent nets
    first = agent.q.net[0].weight
    assert first.shape == (4, 12, 64)  # (agents, obs_dim, hidden)
    controller = make_controller("dqn", checkpoint=str(tmp_path / "m.pt"))
    env = make_env(net="grid2x2", demand="P1", horizon=200)
    metrics = run_episode(env, controller, seed=5)
    assert metrics["seconds"] == 200
    obs = np.random.default_rng(0).random((4, 12)).astype(np.float32) * 5
    alone = []
    with torch.no_grad():  # row a through agent a's own weights, one layer at a time
        for a in range(4):
            x = torch.as_tensor(obs[a])
            for layer in agent.q.net:
                x = x @ layer.weight[a] + layer.bias[a] if isinstance(layer, AgentLinear) else layer(x)
            alone.append(x.numpy())
    assert np.allclose(controller.q_values(obs), np.stack(alone), atol=1e-5)
    other = make_env(net="arterial3", demand="P1", horizon=60)
    forced = make_controller("dqn", checkpoint=str(tmp_path / "m.pt"), force=True)
    with pytest.raises(ControllerError, match="one network per agent for 4 agents; this env has 3"):
        forced.check(other)


def _train_grid2x2(tmp_path, horizon, validate_every=0, **dqn):
    """One short training episode on grid2x2 (P1), checkpoint ``tmp_path / "m.pt"``; with
    ``validate_every`` 1, one validation run after it (model selection)."""
    config = DQNConfig(batch_size=8, buffer_size=400, **dqn)
    return train(
        TrainConfig(
            net="grid2x2",
            demand="P1",
            episodes=1,
            seed=0,
            env_options={"horizon": horizon},
            dqn=config,
            checkpoint=tmp_path / "m.pt",
            validate_every=validate_every,
            validation_runs=1,
        ),
        validate if validate_every else None,
    )


def test_shared_dqn_holds_every_agents_transitions(tmp_path):
    agent = _train_grid2x2(tmp_path, 120)
    assert agent.n_agents == 4
    stored = len(agent.buffer)
    assert stored == 4 * agent.decisions
    observed = agent.buffer.obs[: agent.decisions]  # (steps, agents, 12)
    assert observed.shape[1] == 4 and not np.array_equal(observed[:, 0], observed[:, 3])


def test_green_wave_offsets_follow_the_travel_time():
    scenario = resolve("arterial3", "P1")
    plans = make_controller("green_wave").plan(read_network(scenario.net_file), scenario.route_files)
    cycle = plans["J0_0"]["cycle"]
    assert {p["cycle"] for p in plans.values()} == {cycle}
    start = {t: sum(p["greens"][:3]) + 3 * 3 + p["offset"] for t, p in plans.items()}
    travel = 150.0 / 13.42
    for k, tls in enumerate(["J0_0", "J0_1", "J0_2"]):
        lag = (start[tls] - start["J0_0"] - k * travel) % cycle  # EW green starts k x travel later
        assert min(lag, cycle - lag) <= 0.5, (tls, lag)


def test_every_baseline_runs_on_an_arterial(make_env):
    for name in ("green_wave", "max_pressure", "actuated"):
        scenario = resolve("arterial3", "P1")
        controller = make_controller(name)
        extra = controller.env_options(scenario, read_network(scenario.net_file), {"horizon": 200})
        env = make_env(net="arterial3", demand="P1", horizon=200, **extra)
        assert run_episode(env, controller, seed=3)["throughput"] > 0


def test_run_command_on_grid2x2_ends_with_a_table_and_files(tmp_path, capsys):
    code = run_cli.main(
        [
            "--net",
            "grid2x2",
            "--episodes",
            "1",
            "--runs",
            "1",
            "--horizon",
            "120",
            "--out",
            str(tmp_path),
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    for name in ("dqn", "max_pressure", "green_wave", "delay_based"):
        assert f"| {name} |" in out
    for name in ("model.pt", "training.csv", "training.png", "eval/summary.csv", "eval/box_avg_queue.png"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_run_command_rejects_a_malformed_network(capsys):
    assert run_cli.main(["--net", "grid0x3", "--no-progress"]) == 2
    assert "accepted forms" in capsys.readouterr().err
