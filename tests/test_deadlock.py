"""The ``deadlocked`` metric: rings of standing vehicles, each waiting for the next."""

from __future__ import annotations

import pytest

from generators.netconvert import run_netconvert
from marl_tsc.env import EnvOptions
from marl_tsc.evaluation import episode_task, plan
from marl_tsc.evaluation_files import METRICS
from marl_tsc.presets import load_preset
from marl_tsc.sim import SimConfig, Simulation
from tests.conftest import ABLATION_CITIES, COLOGNE3, NO_SCENARIOS


def test_no_deadlock_on_the_paper_intersection(make_env):
    env = make_env(horizon=600)
    env.reset(seed=0)
    while env.agents:
        _, _, _, _, infos = env.step({"C": 0})  # one phase for 600 s: long queues, no ring
    metrics = infos["C"]["metrics"]
    assert metrics["deadlocked"] == 0 and metrics["final_queue"] > 10


def _lqf_on_cologne3(seed: int, preset: str = "resco_unblock_id") -> dict:
    """One evaluation episode of cologne3 under tuned longest-queue-first, in the env of a
    city preset, as the evaluation runs it (in a fresh simulator): its row of metrics."""
    options = load_preset(ABLATION_CITIES / f"{preset}.toml").env
    (task,) = plan(str(COLOGNE3), None, ["lqf"], 1, seed, options, {"lqf": {"upstream": True}})
    return episode_task(task)


@pytest.mark.skipif(not COLOGNE3.is_file(), reason=NO_SCENARIOS)
def test_cologne3_ring_of_u_turns_counts_as_deadlocked():
    """Evaluation seed 100005 under tuned lqf: four vehicles on the 10.76-m edges 241660955#13 /
    -241660955#13 (two waiting to U-turn one way, one U-turning the other way inside junction
    360084, one behind it) stand in a ring from about 27150 s to the end (docs/cities.md,
    "Junction deadlocks"); seed 100000 has no ring."""
    ringed, clear = _lqf_on_cologne3(100005), _lqf_on_cologne3(100000)
    assert ringed["deadlocked"] == 4 and ringed["delay"] > 60
    assert clear["deadlocked"] == 0 and clear["delay"] < 30
    assert ringed["released"] == clear["released"] == 0  # without release_rings nothing moves


@pytest.mark.skipif(not COLOGNE3.is_file(), reason=NO_SCENARIOS)
def test_release_rings_breaks_the_ring_and_leaves_other_runs_alone():
    """Preset ``resco_city_release`` (env option ``release_rings``): the same ring of seed 100005
    is found (4 vehicles) and one vehicle is moved on, so the hour ends near the delay of a run
    without a ring and nearly every vehicle arrives; seed 100000, with no ring, gives the very
    same numbers as without the option. Nothing teleports or collides."""
    ringed, clear = (_lqf_on_cologne3(s, "resco_city_release") for s in (100005, 100000))
    assert ringed["deadlocked"] == 4 and ringed["released"] == 1
    assert ringed["delay"] < 30 and ringed["throughput"] > 2800
    assert ringed["teleports"] == ringed["collisions"] == 0
    plain = _lqf_on_cologne3(100000, "resco_city")
    assert clear["released"] == 0
    assert {k: clear[k] for k in METRICS} == {k: plain[k] for k in METRICS}


def test_release_rings_must_be_a_bool():
    with pytest.raises(TypeError, match="option 'release_rings' must be True or False"):
        EnvOptions(release_rings="yes")


@pytest.fixture(scope="module")
def fork_net(tmp_path_factory):
    """a -> b -> c, then straight to d or left to e. Edge bc (2 lanes, 100 m): only lane 0
    continues to cd, only lane 1 to ce."""
    folder = tmp_path_factory.mktemp("fork")
    nodes = {"a": (0, 0), "b": (100, 0), "c": (200, 0), "d": (300, 0), "e": (200, 100)}
    (folder / "n.nod.xml").write_text(
        "<nodes>" + "".join(f'<node id="{k}" x="{x}" y="{y}"/>' for k, (x, y) in nodes.items()) + "</nodes>"
    )
    lanes = {"ab": 1, "bc": 2, "cd": 1, "ce": 1}
    (folder / "n.edg.xml").write_text(
        "<edges>"
        + "".join(f'<edge id="{e}" from="{e[0]}" to="{e[1]}" numLanes="{n}"/>' for e, n in lanes.items())
        + "</edges>"
    )
    (folder / "n.con.xml").write_text(
        '<connections><connection from="bc" to="cd" fromLane="0" toLane="0"/>'
        '<connection from="bc" to="ce" fromLane="1" toLane="0"/></connections>'
    )
    net = folder / "n.net.xml"
    run_netconvert({k: folder / f"n.{k[:3]}.xml" for k in ("nodes", "edges", "connections")}, net)
    routes = folder / "n.rou.xml"
    routes.write_text(  # v drives a-b-c-d; a parked car halves lane bc_0, so bc_1 has the wider gap
        '<routes><vType id="car" length="5" minGap="2.5"/>'
        '<vehicle id="blocker" type="car" depart="0" departLane="0" departPos="50">'
        '<route edges="bc cd"/><stop lane="bc_0" endPos="55" duration="1000"/></vehicle>'
        '<vehicle id="v" type="car" depart="0" departPos="10"><route edges="ab bc cd"/></vehicle>'
        "</routes>"
    )
    return net, routes


def test_a_released_vehicle_lands_on_a_lane_that_leads_on(fork_net):
    """As SUMO's teleport does, the move keeps to the lanes that continue along the route: v
    lands on bc_0 (to cd), not on bc_1 (to ce) with its wider gap, and drives on to d."""
    net, routes = fork_net
    with Simulation(SimConfig(net, (routes,), seed=0, lanes=())) as sim:
        api = sim.api
        sim.step()
        assert api.vehicle.getRoadID("v") == "ab" and api.vehicle.getLaneID("blocker") == "bc_0"
        assert sim.release_ring(["v"]) == "v"
        (move,) = sim.releases
        assert move["from_lane"] == "ab_0" and move["to_lane"] == "bc_0" and move["leads_on"]
        sim.step()
        assert api.vehicle.getLaneID("v") == "bc_0"
        roads = set()
        for _ in range(60):
            sim.step()
            roads |= {api.vehicle.getRoadID("v")} if "v" in api.vehicle.getIDList() else set()
        assert "cd" in roads and "ce" not in roads and "v" not in api.vehicle.getIDList()
