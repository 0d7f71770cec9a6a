"""Table III arrivals: binomial, one Bernoulli draw per second per movement."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from generators import paper


def _arrivals(make_env, demand, seed):
    env = make_env(demand=demand, horizon=1800)
    env.reset(seed=seed)
    api = env.simulation.api
    counts: Counter[str] = Counter()
    sim = env.simulation
    while sim.time() < 1800:
        sim.step()
        for vehicle in api.simulation.getLoadedIDList():
            counts[vehicle.rsplit(".", 1)[0]] += 1
    env.close()
    return counts


def _within_binomial(count: int, n: int, p: float, z: float = 4.5) -> bool:
    mean, sd = n * p, math.sqrt(n * p * (1 - p))
    return abs(count - mean) <= z * sd


def test_p1_arrivals_per_movement_are_binomial(make_env):
    counts = _arrivals(make_env, "P1", seed=3)
    for flow in paper.pattern_flows("P1"):
        n = int(flow.end - flow.begin)
        assert _within_binomial(counts[flow.id], n, flow.rate), (flow.id, counts[flow.id], n * flow.rate)
    # the major road really is heavier: E-W through expects 180 vehicles, N-S through 90
    assert counts["E_s"] + counts["W_s"] > 1.5 * (counts["N_s"] + counts["S_s"])


def test_p4_through_rates_change_at_600_and_1200_seconds(make_env):
    counts = _arrivals(make_env, "P4", seed=4)
    segments = {f.id: f for f in paper.pattern_flows("P4")}
    assert segments["W_s_0"].end == 600 and segments["W_s_1"].begin == 600
    assert segments["E_s_0"].end == 1200 and segments["E_s_1"].begin == 1200
    for name, flow in segments.items():
        n = int(flow.end - flow.begin)
        assert _within_binomial(counts[name], n, flow.rate), (name, counts[name], n * flow.rate)
    assert counts["W_s_0"] / 600 > 2 * counts["W_s_1"] / 1200


def test_unknown_pattern_is_named():
    with pytest.raises(ValueError, match=r"P5.*P1"):
        paper.pattern_flows("P5")
