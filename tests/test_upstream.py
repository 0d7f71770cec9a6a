"""Env option ``upstream``: an agent also watches the lanes that feed its approaches through
junctions without a signal (real networks have incoming edges under 1 m, whose queue stands on
the edge behind them); the metrics keep counting the incoming lanes only."""

from __future__ import annotations

import numpy as np
import pytest

import marl_tsc
from generators.netconvert import run_netconvert
from marl_tsc.controllers import ControllerError, make_controller
from marl_tsc.state import upstream_feeds, upstream_lanes
from marl_tsc.topology import read_network


@pytest.fixture(scope="module")
def split_approach(tmp_path_factory):
    """A signalised cross C whose north approach is split by an unsignalised node M: the edge
    N->M (2 lanes, 150 m) feeds M->C (2 lanes, 20 m); further up, F->N (150 m)."""
    folder = tmp_path_factory.mktemp("split")
    nodes = {
        "F": (0, 400),
        "N": (0, 250),
        "M": (0, 100),
        "C": (0, 80),
        "E": (200, 80),
        "S": (0, -120),
        "W": (-200, 80),
    }
    kinds = {"C": "traffic_light", "M": "priority"}
    (folder / "n.nod.xml").write_text(
        "<nodes>"
        + "".join(
            f'<node id="{k}" x="{x}" y="{y}" type="{kinds.get(k, "priority")}"/>'
            for k, (x, y) in nodes.items()
        )
        + "</nodes>"
    )
    roads = [("F", "N"), ("N", "M"), ("M", "C"), ("E", "C"), ("S", "C"), ("W", "C")]
    edges = [(a, b) for a, b in roads] + [(b, a) for a, b in roads]
    (folder / "n.edg.xml").write_text(
        "<edges>"
        + "".join(f'<edge id="{a}{b}" from="{a}" to="{b}" numLanes="2" speed="13.9"/>' for a, b in edges)
        + "</edges>"
    )
    (folder / "n.con.xml").write_text("<connections/>")
    net = folder / "n.net.xml"
    run_netconvert(
        {"nodes": folder / "n.nod.xml", "edges": folder / "n.edg.xml", "connections": folder / "n.con.xml"},
        net,
    )
    routes = folder / "n.rou.xml"
    routes.write_text(
        '<routes><vType id="car"/>'
        '<flow id="fs" type="car" from="FN" to="CS" begin="0" end="600" probability="0.3"/>'
        '<flow id="fe" type="car" from="FN" to="CE" begin="0" end="600" probability="0.1"/>'
        '<flow id="ew" type="car" from="EC" to="CW" begin="0" end="600" probability="0.3"/>'
        '<flow id="we" type="car" from="WC" to="CE" begin="0" end="600" probability="0.3"/>'
        "</routes>"
    )
    return net, routes


def test_the_walk_goes_back_through_unsignalised_junctions_within_range(split_approach):
    net, _ = split_approach
    network = read_network(net)
    assert upstream_lanes(network, "C", 50.0) == ("NM_0", "NM_1")
    assert upstream_lanes(network, "C", 200.0) == ("NM_0", "NM_1", "FN_0", "FN_1")
    assert upstream_feeds(network, "C", 200.0) == {"MC": ("NM_0", "NM_1", "FN_0", "FN_1")}
    grid = marl_tsc.parallel_env(net="grid2x2", demand="P1")
    assert all(upstream_lanes(grid.network, a, 500.0) == () for a in grid.possible_agents), (
        "a signalised junction's approaches are its own; generated entries start at the boundary"
    )


def test_the_agent_sees_the_upstream_queue_and_the_metrics_do_not_change(split_approach):
    net, routes = split_approach
    kwargs = {"net": net, "route_files": [routes], "horizon": 300, "observation": "queue_moving_phase"}
    plain, watching = marl_tsc.parallel_env(**kwargs), marl_tsc.parallel_env(**kwargs, upstream=200.0)
    lanes = len(read_network(net).junctions["C"].incoming_lanes)
    assert watching.layout.max_lanes == plain.layout.max_lanes + 4
    runs = []
    for env in (plain, watching):
        env.reset(seed=1)
        api, upstream_seen = env.simulation.api, 0
        while env.agents:
            obs, _, _, _, infos = env.step({"C": 1})  # starve the north approach
            if env is watching and env.agents:
                halting = [
                    api.lane.getLastStepHaltingNumber(lane) for lane in ("NM_0", "NM_1", "FN_0", "FN_1")
                ]
                assert obs["C"][lanes : lanes + 4].tolist() == halting
                upstream_seen = max(upstream_seen, sum(halting))
        runs.append(infos["C"]["metrics"])
    assert upstream_seen > 10, "the starved approach's queue reaches back past M"
    assert runs[0] == runs[1], "same traffic, same metrics: they count the incoming lanes only"
    with pytest.raises(ValueError, match="option 'upstream' must be a distance >= 0 m"):
        marl_tsc.parallel_env(**kwargs, upstream=-1)
    assert np.all(np.isfinite(obs["C"]))


@pytest.mark.parametrize("name", ["max_pressure", "lqf"])
def test_baselines_count_the_lanes_feeding_the_approaches_they_serve(split_approach, name):
    net, routes = split_approach
    kwargs = {"net": net, "route_files": [routes], "horizon": 120}
    feeding = ("NM_0", "NM_1", "FN_0", "FN_1")
    env = marl_tsc.parallel_env(**kwargs, upstream=200.0)
    plain, counting = make_controller(name), make_controller(name, upstream=True)
    counting.check(env)
    env.reset(seed=1)
    for controller in (plain, counting):
        controller.reset(env, 1)
    column = [env.layout.lanes.index(lane) for lane in feeding]
    junction = env.network.junctions["C"]
    for p, phase in enumerate(env.phases["C"]):
        serves_north = any(junction.link_at[i].from_edge == "MC" for i in phase.green)
        assert counting._weights["C"][p, column].tolist() == [float(serves_north)] * 4, phase
        assert plain._weights["C"][p, column].tolist() == [0.0] * 4
        others = np.delete(np.arange(len(env.layout.lanes)), column)
        assert counting._weights["C"][p, others].tolist() == plain._weights["C"][p, others].tolist()
    assert any(any(junction.link_at[i].from_edge == "MC" for i in phase.green) for phase in env.phases["C"])
    with pytest.raises(ControllerError, match="set the env option 'upstream'"):
        counting.check(marl_tsc.parallel_env(**kwargs))
    with pytest.raises(ControllerError, match="upstream must be true or false"):
        make_controller(name, upstream="yes")


def test_phase_demand_counts_what_each_phase_serves_upstream_included(split_approach):
    """Observation ``queue_moving_phase_demand``: per phase, the halting (and moving) vehicles on
    the lanes its green serves, the feeding lanes of the approaches it serves included: the
    halting sum is lqf's score for that phase, and the north phase's includes the queue on NM / FN."""
    net, routes = split_approach
    env = marl_tsc.parallel_env(
        net=net, route_files=[routes], horizon=300, observation="queue_moving_phase_demand", upstream=200.0
    )
    width, phases = env.layout.max_lanes, env.layout.max_actions
    assert env.observation_spaces["C"].shape == (2 * width + 3 * phases + 1,)
    lqf = make_controller("lqf", upstream=True)
    env.reset(seed=1)
    lqf.reset(env, 1)
    junction = env.network.junctions["C"]
    north = [
        p
        for p, phase in enumerate(env.phases["C"])
        if any(junction.link_at[i].from_edge == "MC" for i in phase.green)
    ]
    api, north_upstream = env.simulation.api, 0
    while env.agents:
        obs, _, _, _, _ = env.step({"C": 1})  # starve the north approach
        if not env.agents:
            break
        base = 2 * width + phases + 1
        halting, moving = obs["C"][base : base + phases], obs["C"][base + phases :]
        scores = lqf._weights["C"] @ env.reading.halting.astype(float)
        assert halting.tolist() == scores.tolist()
        served = env.layout.phase_lanes[0] @ env.layout.gather(env.reading.vehicles - env.reading.halting)[0]
        assert moving.tolist() == served.tolist()
        feeding = sum(api.lane.getLastStepHaltingNumber(lane) for lane in ("NM_0", "NM_1", "FN_0", "FN_1"))
        assert all(halting[p] >= feeding for p in north)
        north_upstream = max(north_upstream, feeding)
    assert north and north_upstream > 10


def test_the_backlog_is_counted_on_the_edges_of_the_agents_lanes_only(split_approach):
    """Vehicles enter the north approach on F->N, 170 m before the light: its backlog is the
    agent's when the upstream lanes are watched, and not without them."""
    net, routes = split_approach
    kwargs = {"net": net, "route_files": [routes], "horizon": 600}
    seen = {}
    for upstream in (0.0, 200.0):
        env = marl_tsc.parallel_env(**kwargs, observation="queue_moving_backlog_phase", upstream=upstream)
        own = env.layout.edges
        assert set(own) == {"MC", "EC", "SC", "WC", *(("NM", "FN") if upstream else ())}
        env.reset(seed=1)
        api, seen[upstream], where = env.simulation.api, 0, 2 * env.layout.max_lanes
        while env.agents:
            obs, _, _, _, _ = env.step({"C": 1})  # starve the north approach
            if env.agents:
                assert obs["C"][where] == sum(len(api.edge.getPendingVehicles(edge)) for edge in own)
                seen[upstream] = max(seen[upstream], len(api.edge.getPendingVehicles("FN")))
        env.close()
    assert seen[200.0] > 0, "the starved approach spills out of the network at F"


def test_one_take_of_every_lane_quantity_equals_gathering_each():
    env = marl_tsc.parallel_env(net="mixed", upstream=200.0)  # junctions of unequal sizes: padding
    layout = env.layout
    assert not layout.lane_mask.all() and not layout.out_mask.all()
    rng = np.random.default_rng(0)
    halting, vehicles = rng.integers(1, 50, (2, len(layout.lanes)))
    waiting = rng.random(len(layout.lanes)) * 100.0
    rows, outgoing = layout.gather_stack(halting, vehicles, waiting)
    assert rows.dtype == outgoing.dtype == np.float32
    for row, values in zip(rows, (halting, vehicles, waiting), strict=True):
        np.testing.assert_array_equal(row, layout.gather(values).astype(np.float32))
    np.testing.assert_array_equal(outgoing, layout.gather_outgoing(halting).astype(np.float32))
