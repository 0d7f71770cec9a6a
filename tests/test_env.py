"""The ParallelEnv on the real paper intersection."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import marl_tsc
from marl_tsc.signal import transition_state
from marl_tsc.sim import Simulation


def test_parallel_api_test_passes(make_env):
    env = make_env(horizon=300)
    parallel_api_test(env, num_cycles=100)


@pytest.mark.parametrize("net", ["single", "mixed"])
def test_aec_conversion_passes_pettingzoo_api_test(make_env, net):
    from pettingzoo.test import api_test
    from pettingzoo.utils.conversions import parallel_to_aec

    api_test(parallel_to_aec(make_env(net=net, demand="P1", horizon=200)), num_cycles=30)


def test_spaces_and_first_observation(make_env):
    env = make_env()
    assert env.possible_agents == ["C"]
    assert env.observation_space("C").shape == (12,)
    assert env.action_space("C").n == 8
    obs, infos = env.reset(seed=1)
    assert obs["C"].shape == (12,) and not obs["C"].any()
    assert infos["C"]["action_mask"].tolist() == [1] * 8


def test_moving_and_phase_observation_reads_sumo(make_env):
    env = make_env(demand="P3", observation="queue_moving_phase", delta=5)
    assert env.observation_space("C").shape == (12 + 12 + 8 + 1,)
    env.reset(seed=3)
    api, lanes = env.simulation.api, env.network.junctions["C"].incoming_lanes
    saw_moving = False
    for action in [2, 2, 2, 5, 5, 0]:
        obs, *_ = env.step({"C": action})
        o = obs["C"]
        halting = [api.lane.getLastStepHaltingNumber(lane) for lane in lanes]
        vehicles = [api.lane.getLastStepVehicleNumber(lane) for lane in lanes]
        assert o[:12].tolist() == halting
        assert o[12:24].tolist() == [v - h for v, h in zip(vehicles, halting, strict=True)]
        assert o[24:32].tolist() == [float(k == action) for k in range(8)]
        saw_moving |= o[12:24].sum() > 0
    assert o[32] == pytest.approx(5 / 60)  # one decision of 5 s into phase 0
    assert saw_moving


def _record_signals(env, monkeypatch):
    """Spy on the real simulation: the signal state SUMO shows after every simulated second."""
    shown: list[tuple[float, str]] = []
    original = Simulation.step

    def step(self):
        reading = original(self)
        shown.append((reading.time, self.signal_state("C")))
        return reading

    monkeypatch.setattr(Simulation, "step", step)
    return shown


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
def test_extend_keeps_phase_and_change_shows_yellow_on_links_losing_green(make_env, monkeypatch):
    env = make_env()
    env.reset(seed=0)
    phases = env.phases["C"]
    shown = _record_signals(env, monkeypatch)

    env.step({"C": 0})  # same phase: extend by delta, no yellow
    assert [t for t, _ in shown] == [float(t) for t in range(1, 11)]
    assert {s for _, s in shown} == {phases[0].state(16)}

    shown.clear()
    env.step({"C": 4})  # NS_through -> N_all: S through/right lose green, N through/right keep it
    yellow = transition_state(phases[0], phases[4], 16)
    assert [s for _, s in shown[:3]] == [yellow] * 3
    assert [s for _, s in shown[3:]] == [phases[4].state(16)] * 10
    assert shown[-1][0] == 23.0
    for i, char in enumerate(yellow):
        lost_green = i in phases[0].green and i not in phases[4].green
        assert (char == "y") == lost_green
        if i in phases[0].green and i in phases[4].green:
            assert char == "G"


def test_reward_is_queue_decrease_measured_directly_in_sumo(make_env):
    env = make_env(horizon=600)
    env.reset(seed=5)
    lanes = [f"{a}-C_{i}" for a in "NESW" for i in range(3)]
    api = env.simulation.api
    total = sum(api.lane.getLastStepHaltingNumber(lane) for lane in lanes)
    rng = np.random.default_rng(0)
    nonzero = 0
    while env.agents:
        obs, rewards, _, _, _ = env.step({"C": int(rng.integers(8))})
        if env.agents:
            now = sum(api.lane.getLastStepHaltingNumber(lane) for lane in lanes)
            assert obs["C"].tolist() == [api.lane.getLastStepHaltingNumber(lane) for lane in lanes]
        else:
            now = int(obs["C"].sum())
        assert rewards["C"] == pytest.approx(total - now)
        nonzero += rewards["C"] != 0
        total = now
    assert nonzero > 5


def _episode(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trace = [obs["C"].copy()]
    for action in actions:
        obs, _, _, truncated, infos = env.step({"C": action})
        trace.append(obs["C"].copy())
        if truncated["C"]:
            return np.array(trace), infos["C"]["metrics"]
    raise AssertionError("episode did not end")


def test_same_seed_same_episode_different_seed_different_episode(make_env):
    env = make_env(horizon=400)
    actions = [int(a) for a in np.random.default_rng(1).integers(8, size=200)]
    trace_a, metrics_a = _episode(env, 11, actions)
    trace_b, metrics_b = _episode(env, 11, actions)
    _, metrics_c = _episode(env, 12, actions)
    assert np.array_equal(trace_a, trace_b) and metrics_a == metrics_b
    assert metrics_a != metrics_c


def test_episode_ends_by_truncation_at_the_horizon_with_metrics(make_env):
    env = make_env(horizon=95)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, terminations, truncations, infos = env.step({"C": steps % 8})
        steps += 1
        assert not terminations["C"]
    assert truncations["C"]
    metrics = infos["C"]["metrics"]
    assert metrics["seconds"] == 95.0
    assert metrics["departed"] > 0 and metrics["throughput"] > 0
    assert metrics["teleports"] == 0.0 and metrics["collisions"] == 0.0
    assert metrics["avg_queue"] >= 0 and metrics["avg_wait"] >= 0


def test_reset_without_seed_advances_the_seed(make_env):
    env = make_env(seed=7, horizon=50)
    env.reset()
    first = env.episode_seed
    env.reset()
    assert (first, env.episode_seed) == (7, 8)


def test_episode_info_follows_gymnasiums_convention_and_the_old_keys_warn(make_env):
    env = make_env(horizon=60)
    env.reset(seed=0)
    total = 0.0
    while env.agents:
        _, rewards, _, _, infos = env.step({"C": 0})
        total += rewards["C"]
    episode, metrics = infos["C"]["episode"], infos["C"]["metrics"]
    assert set(episode) == {"r", "l", "t"} and episode["r"] == pytest.approx(total) and episode["l"] == 6
    assert episode["t"] == metrics["seconds"] == 60  # simulated, not wall, seconds: deterministic
    with pytest.warns(DeprecationWarning, match=r"read infos\[agent\]\['metrics'\]\['avg_queue'\]"):
        assert episode["avg_queue"] == metrics["avg_queue"]
    with pytest.raises(KeyError):
        episode["no_such_metric"]


def test_traci_backend_gives_the_same_episode_and_a_second_env_falls_back_to_it():
    """Two envs in one process: the second cannot have libsumo, so "auto" gives it TraCI (with a
    warning); same seed and actions, same observations, rewards and metrics."""
    first = marl_tsc.parallel_env(net="grid2x2", horizon=120)
    second = marl_tsc.parallel_env(net="grid2x2", horizon=120)
    try:
        obs_a, _ = first.reset(seed=5)
        with pytest.warns(UserWarning, match="runs SUMO through TraCI"):
            obs_b, _ = second.reset(seed=5)
        assert second.simulation.config.backend == "traci"
        rng = np.random.default_rng(0)
        while first.agents:
            actions = {a: int(rng.integers(8)) for a in first.agents}
            obs_a, rew_a, _, _, info_a = first.step(actions)
            obs_b, rew_b, _, _, info_b = second.step(actions)
            assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a) and rew_a == rew_b
        assert info_a["J0_0"]["metrics"] == info_b["J0_0"]["metrics"]
    finally:
        first.close()
        second.close()


def test_pettingzoos_seed_test_passes_on_the_paper_intersection():
    from pettingzoo.test import parallel_seed_test

    parallel_seed_test(lambda: marl_tsc.parallel_env(net="single", horizon=60))  # two envs, one process
