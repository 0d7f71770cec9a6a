"""Observation ``queue_moving_near_phase``: the vehicles within 100 m of each stop line, read
from the real SUMO on the paper's single intersection (150-m lanes)."""

from __future__ import annotations

import numpy as np

from marl_tsc.state import NEAR_METRES
from tests.conftest import two_standing_pairs


def _state(tmp_path, make_env, **options):
    env, _ = two_standing_pairs(tmp_path, make_env, **options)
    env._read_traffic()
    return env, env._snapshot()


def test_near_counts_the_vehicles_within_100_m_of_the_stop_line_only(tmp_path, make_env):
    assert NEAR_METRES == 100.0
    env, state = _state(tmp_path, make_env, observation="queue_moving_near_phase")
    row = {env.layout.lanes[index]: k for k, index in enumerate(env.layout.lane_index[0])}
    assert state.vehicles[0, row["E-C_1"]] == 2 and state.vehicles[0, row["N-C_1"]] == 2
    assert state.near[0, row["E-C_1"]] == 2, "10-20 m before the stop line: within range"
    assert state.near[0, row["N-C_1"]] == 0, "130-140 m before it: beyond range"
    assert state.near.sum() == 2

    obs = env._observe(state)[0]
    lanes = env.layout.max_lanes
    assert env.observation_spaces["C"].shape == (3 * lanes + env.layout.max_actions + 1,)
    np.testing.assert_array_equal(obs[2 * lanes : 3 * lanes], state.near[0])
    np.testing.assert_array_equal(obs[:lanes], state.halting[0])  # queue_moving_phase's entries first


def test_near_is_read_only_when_asked_for(tmp_path, make_env):
    env, state = _state(tmp_path, make_env)
    assert not env._read_near and state.near is None
