"""Heterogeneous junctions: program phases, padding and masks, .sumocfg scenarios, the RESCO delay,
on a generated network with a T-junction and a two-lane approach (and on the city scenarios of
../shared when present)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import torch

import marl_tsc
from generators import named
from generators.netconvert import run_netconvert
from marl_tsc import evaluation as ev
from marl_tsc.controllers import DQNController
from marl_tsc.dqn import DQNConfig, select_actions
from marl_tsc.env import TrafficSignalEnv, stack_masks
from marl_tsc.scenario import resolve
from marl_tsc.signal import program_phases, transition_state
from marl_tsc.sim import SimConfig, Simulation
from marl_tsc.topology import NetworkFileError, read_network
from marl_tsc.training import TrainConfig, train
from tests.conftest import NO_SCENARIOS, SCENARIOS

CITIES = {"cologne1": 1, "cologne3": 3, "ingolstadt7": 7}


@pytest.fixture(scope="module")
def mixed() -> tuple[Path, Path]:
    return named.cached_scenario("mixed", "P1")


def test_mixed_network_has_padded_observations_and_masked_actions(make_env):
    env = make_env(net="mixed", demand="P1", horizon=120, action_spaces="padded")
    assert env.possible_agents == ["J0_0", "J0_1", "J0_2"]
    # J0_0: paper layout (8 phases); J0_1: T-junction, J0_2: two-lane arm -> their programs' greens
    assert env.layout.n_actions.tolist() == [8, 3, 4]
    assert env.layout.lane_mask.sum(axis=1).tolist() == [12, 7, 11]
    assert env.observation_space("J0_1").shape == (12,)
    assert env.action_space("J0_1").n == 8
    observations, infos = env.reset(seed=3)
    assert infos["J0_1"]["action_mask"].tolist() == [1, 1, 1, 0, 0, 0, 0, 0]
    assert infos["J0_2"]["action_mask"].tolist() == [1, 1, 1, 1, 0, 0, 0, 0]
    rng = np.random.default_rng(0)
    while env.agents:
        for agent, n in (("J0_1", 7), ("J0_2", 11)):
            assert not observations[agent][n:].any()  # padding stays zero
            lanes = env.network.junctions[agent].incoming_lanes
            api = env.simulation.api
            assert observations[agent][:n].tolist() == [api.lane.getLastStepHaltingNumber(x) for x in lanes]
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        observations, _, _, _, infos = env.step(actions)


@pytest.mark.parametrize("view", ["own", "padded"])
def test_a_masked_action_is_refused_naming_the_agent(make_env, view):
    env = make_env(net="mixed", demand="P1", horizon=60, action_spaces=view)
    env.reset(seed=0)
    with pytest.raises(
        ValueError, match=r"action 5 for agent 'J0_1' is outside its action space \[0, 1, 2\]"
    ):
        env.step({"J0_0": 0, "J0_1": 5, "J0_2": 0})


def test_own_action_spaces_are_each_junctions_phases(make_env):
    """The default view: every agent's ``Discrete(n)`` is its own phases, its mask all ones of
    length n, and any action sampled from the space is accepted (PettingZoo's contract)."""
    env = make_env(net="mixed", demand="P1", horizon=120)
    assert [env.action_space(a).n for a in env.possible_agents] == [8, 3, 4]
    _, infos = env.reset(seed=3)
    assert infos["J0_1"]["action_mask"].tolist() == [1, 1, 1]
    padded = stack_masks(infos, env.agents, env.layout.max_actions)
    assert padded.tolist()[1:] == [[1, 1, 1, 0, 0, 0, 0, 0], [1, 1, 1, 1, 0, 0, 0, 0]]
    for agent in env.agents:
        env.action_space(agent).seed(0)
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
    assert env.observation_space("J0_1").shape == (12,)  # observations stay padded in both views
    with pytest.raises(ValueError, match=r"action_spaces must be one of \['own', 'padded'\], got 'mine'"):
        make_env(net="mixed", action_spaces="mine")


def test_pettingzoo_parallel_seed_test_passes_on_the_mixed_network():
    from pettingzoo.test import parallel_seed_test

    parallel_seed_test(lambda: marl_tsc.parallel_env(net="mixed", horizon=60))


def test_a_trained_model_acts_alike_in_either_view(tmp_path):
    """A shared DQN trained in the padded view runs in the default view: the controller pads
    each "own" mask to its width, so its greedy actions equal those for the padded masks."""
    config = TrainConfig(
        net="mixed", demand="P1", episodes=1, env_options={"horizon": 120},
        dqn=DQNConfig(batch_size=8), checkpoint=tmp_path / "model.pt",
    )  # fmt: skip
    train(config)
    controller = DQNController(tmp_path / "model.pt")
    env = marl_tsc.parallel_env(net="mixed", demand="P1", horizon=120)
    controller.check(env)
    observations, infos = env.reset(seed=4)
    controller.reset(env, 4)
    steps = 0
    while env.agents:
        masks = stack_masks(infos, env.agents, env.layout.max_actions)
        padded = {a: {**infos[a], "action_mask": masks[i]} for i, a in enumerate(env.agents)}
        actions = controller.act(observations, infos)
        assert actions == controller.act(observations, padded)
        assert all(env.action_space(a).contains(actions[a]) for a in env.agents)
        observations, _, _, _, infos = env.step(actions)
        steps += 1
    assert steps > 5


def test_program_phases_are_the_programs_greens_and_yellow_only_on_links_losing_green(mixed, make_env):
    junction = read_network(mixed[0]).junctions["J0_1"]
    greens = [s for s in junction.program_states if "y" not in s]
    assert [p.state(junction.n_links) for p in program_phases(junction)] == greens

    env = make_env(net="mixed", demand="P1", horizon=200)
    env.reset(seed=1)
    sim = env.simulation
    phases = env.phases["J0_1"]
    for target in (2, 0, 1):
        before = phases[env._machines["J0_1"].current]
        env.step({"J0_0": 0, "J0_1": target, "J0_2": 0})
        assert sim.signal_state("J0_1") == phases[target].state(junction.n_links)
        yellow = transition_state(before, phases[target], junction.n_links)
        for i, char in enumerate(yellow):
            losing = i in before.green and i not in phases[target].green
            assert (char == "y") == losing
            if i in before.green and i in phases[target].green:
                assert char == before.state(junction.n_links)[i]  # G stays G, g stays g


def test_a_light_with_a_single_green_is_not_an_agent(mixed, tmp_path, make_env):
    text = mixed[0].read_text()
    single_green = '<tlLogic id="J0_1" type="static" programID="0" offset="0">\n' + (
        '        <phase duration="90" state="GGGGGGGG"/>\n    </tlLogic>'
    )
    text = re.sub(r'<tlLogic id="J0_1".*?</tlLogic>', single_green, text, flags=re.S)
    net = tmp_path / "mixed.net.xml"
    net.write_text(text)
    env = make_env(net=str(net), demand=None, route_files=[str(mixed[1])], horizon=30)
    assert env.possible_agents == ["J0_0", "J0_2"]
    assert env.uncontrolled == ("J0_1",)
    env.reset(seed=0)
    env.step({"J0_0": 1, "J0_2": 1})
    assert env.simulation.signal_state("J0_1") == "GGGGGGGG"  # its own program still runs


def test_dqn_never_chooses_a_masked_action_greedy_or_exploring():
    q = torch.nn.Linear(4, 8)
    with torch.no_grad():
        q.weight.zero_()
        q.bias.copy_(torch.tensor([0, 0, 0, 9, 9, 9, 9, 9], dtype=torch.float32))  # padding looks best
    mask = np.zeros((2, 8), dtype=np.int8)
    mask[:, :3] = 1
    obs = np.zeros((2, 4), dtype=np.float32)
    rng = np.random.default_rng(0)
    for eps in (0.0, 1.0, 0.5):
        for _ in range(50):
            assert select_actions(q, obs, mask, eps, rng).max() < 3


def test_shared_dqn_trains_on_the_mixed_network(tmp_path):
    config = TrainConfig(
        net="mixed",
        demand="P1",
        episodes=1,
        env_options={"horizon": 200},
        dqn=DQNConfig(batch_size=8),
    )
    agent = train(config)
    row = agent.log[0]
    counts = [row[f"action_{k}"] for k in range(8)]
    assert sum(counts) > 0 and row["loss"] == row["loss"]  # learned (finite loss)


@pytest.mark.parametrize("controller", ["fixed", "actuated", "delay_based", "max_pressure", "lqf"])
def test_baselines_run_on_the_mixed_network(controller):
    (task,) = ev.plan("mixed", ["P1"], [controller], runs=1, env_options={"horizon": 300})
    row = ev.episode_task(task)
    assert row["throughput"] > 0 and row["delay"] >= 0


def test_actuated_cycles_the_t_junctions_own_greens(mixed, make_env):
    from marl_tsc.controllers import make_controller

    controller = make_controller("actuated")
    network = read_network(mixed[0])
    options = controller.env_options(resolve("mixed", "P1"), network, {"horizon": 300})
    env = make_env(net="mixed", demand="P1", horizon=300, **options)
    env.reset(seed=0)
    junction = network.junctions["J0_1"]
    greens = {p.state(junction.n_links) for p in program_phases(junction)}
    seen = set()
    for _ in range(300):
        env.simulation.step()
        seen.add(env.simulation.signal_state("J0_1"))
    assert greens <= seen
    assert all(s in greens or "y" in s for s in seen)


def test_fixed_runs_the_networks_own_program_off_the_paper_layout(mixed):
    from marl_tsc.controllers import make_controller

    network = read_network(mixed[0])
    options = make_controller("fixed").env_options(resolve("mixed", "P1"), network, {})
    assert options == {"sumo_program": "network"}


def _tripinfo_total(path: Path, field: str = "timeLoss") -> tuple[float, int]:
    trips = list(ET.parse(path).getroot().iter("tripinfo"))
    return sum(float(t.get(field)) + float(t.get("departDelay")) for t in trips), len(trips)


def test_delay_matches_sumos_tripinfo_and_counts_vehicles_never_inserted(mixed, tmp_path):
    routes = tmp_path / "burst.rou.xml"
    vehicles = "".join(
        f'<vehicle id="v{k}" depart="0" departLane="0"><route edges="W0-J0_0 J0_0-J0_1"/></vehicle>'
        for k in range(60)
    )
    routes.write_text(f"<routes>{vehicles}</routes>")
    tripinfo = tmp_path / "tripinfo.xml"
    config = SimConfig(
        net_file=mixed[0],
        route_files=(routes,),
        seed=0,
        lanes=(),
        extra_args=("--tripinfo-output", str(tripinfo), "--tripinfo-output.write-unfinished", "true"),
    )
    with Simulation(config) as sim:
        for t in range(120):
            if t < 60:  # all red at J0_0 for a minute: the burst backs up onto its entry lane
                sim.set_signal_state("J0_0", "r" * 16)
            sim.step()
        pending = len(sim.api.simulation.getPendingVehicles())
        total, count = sim.delay()
        totals = sim.trip_totals()
        now = sim.time()
    assert pending > 0
    finished_or_running, trips = _tripinfo_total(tripinfo)
    assert count == trips + pending
    # each never-inserted vehicle of the burst (scheduled at 0 s) adds `now` seconds
    assert total == pytest.approx(finished_or_running + pending * now, abs=0.01 * trips + 1e-6)
    # travel and stopped time from the same records: SUMO's own tripinfo fields, unfinished included
    for ours, field in (("travel_time", "duration"), ("waiting_time", "waitingTime")):
        theirs, _ = _tripinfo_total(tripinfo, field)
        assert totals[ours] == pytest.approx(theirs + pending * now, abs=0.01 * trips + 1), ours
    assert totals["waiting_time"] > pending * now > 0  # the vehicles held at the red light waited
    # the departure delay alone: tripinfo's departDelay (counted twice by _tripinfo_total)
    doubled, _ = _tripinfo_total(tripinfo, "departDelay")
    assert totals["depart_delay"] == pytest.approx(doubled / 2 + pending * now, abs=0.01 * trips + 1)
    assert totals["depart_delay"] > pending * now and totals["delay"] > totals["depart_delay"]


def test_sumocfg_brings_its_routes_and_time_window(mixed, tmp_path, make_env):
    cfg = tmp_path / "mixed.sumocfg"
    cfg.write_text(
        f'<configuration><input><net-file value="{mixed[0]}"/><route-files value="{mixed[1]}"/>'
        '</input><time><begin value="100"/><end value="250"/></time></configuration>'
    )
    env = make_env(net=str(cfg), demand=None)
    assert env.horizon == 150
    _, infos = env.reset(seed=0)
    assert infos["J0_0"]["time"] == 100.0
    while env.agents:
        _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 0))
    assert infos["J0_0"]["metrics"]["seconds"] == 150.0
    assert infos["J0_0"]["time"] == 250.0
    # the trip totals the episode's delay came from stay readable after the simulation closed
    totals = env.last_trip_totals
    assert totals["vehicles"] > 0 and 0 <= totals["depart_delay"] < totals["delay"]
    assert totals["delay"] / totals["vehicles"] == pytest.approx(infos["J0_0"]["metrics"]["delay"])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<configuration><input/></configuration>", r"exactly one net-file"),
        ("<routes/>", r"root element <routes>; expected a SUMO <configuration>"),
        ("<configuration", r"not well-formed XML"),
        (
            '<configuration><input><net-file value="x.net.xml"/></input>'
            '<time><begin value="50"/><end value="10"/></time></configuration>',
            r"end 10 s is not after begin 50 s",
        ),
    ],
)
def test_bad_sumocfg_is_named(tmp_path, text, message):
    cfg = tmp_path / "bad.sumocfg"
    cfg.write_text(text)
    with pytest.raises(NetworkFileError, match=message):
        resolve(str(cfg))


def test_a_sumocfg_needs_no_demand_argument(mixed, tmp_path):
    cfg = tmp_path / "m.sumocfg"
    cfg.write_text(
        f'<configuration><input><net-file value="{mixed[0]}"/><route-files value="{mixed[1]}"/>'
        "</input></configuration>"
    )
    env = TrafficSignalEnv(net=str(cfg))  # its own routes, no demand=None needed
    assert env.scenario.route_files == (Path(mixed[1]),) and env.scenario.name == "m"


def test_a_sumocfg_refuses_a_pattern_demand(mixed, tmp_path):
    cfg = tmp_path / "m.sumocfg"
    cfg.write_text(
        f'<configuration><input><net-file value="{mixed[0]}"/><route-files value="{mixed[1]}"/>'
        "</input></configuration>"
    )
    with pytest.raises(ValueError, match=r"carries its own routes; give no demand"):
        TrafficSignalEnv(net=str(cfg), demand="P2")


@pytest.mark.skipif(not SCENARIOS.is_dir(), reason=NO_SCENARIOS)
@pytest.mark.parametrize("city", sorted(CITIES))
def test_city_scenarios_run_with_their_own_phases(city):
    cfg = SCENARIOS / city / f"{city}.sumocfg"
    env = TrafficSignalEnv(net=str(cfg), demand=None, horizon=120)
    try:
        assert len(env.possible_agents) == CITIES[city]
        _, infos = env.reset(seed=0)
        assert infos[env.possible_agents[0]]["time"] == env.scenario.begin > 0
        while env.agents:
            actions = {a: int(np.flatnonzero(infos[a]["action_mask"])[-1]) for a in env.agents}
            _, _, _, _, infos = env.step(actions)
        assert infos[env.possible_agents[0]]["metrics"]["departed"] > 0
    finally:
        env.close()


def test_program_phases_drop_yellow_all_red_and_repeats_and_keep_partial_greens(mixed):
    from dataclasses import replace

    from marl_tsc.signal import junction_phases

    junction = read_network(mixed[0]).junctions["J0_1"]
    program = ("GGgrrrrr", "yyyrrrrr", "rrrrrrrr", "rrrGGGGr", "rrryyyyr", "GGgrrrrr", "rrrrrrrG")
    odd = replace(junction, program_states=program)
    phases = program_phases(odd)
    assert [p.state(8) for p in phases] == ["GGgrrrrr", "rrrGGGGr", "rrrrrrrG"]
    assert phases[0].green == frozenset({0, 1, 2})  # permissive g counts as green
    assert transition_state(phases[0], phases[1], 8) == "yyyrrrrr"
    only_one = replace(junction, program_states=("GGGGGGGG", "yyyyyyyy", "rrrrrrrr"))
    assert len(junction_phases(only_one)) == 1  # the env leaves such a light to its program


def test_a_rail_signal_is_not_an_agent_and_does_not_stop_the_network(tmp_path):
    """OSM imports carry rail signals: their connections name the junction as tl, with no
    program. The road signal is the only agent; the env runs with the train line beside it."""
    nodes = {"C": (0, 0, "traffic_light"), "N": (0, 200, "priority"), "S": (0, -200, "priority")}
    nodes |= {"E": (200, 0, "priority"), "W": (-200, 0, "priority")}
    nodes |= {"R0": (-200, 300, "priority"), "R": (0, 300, "rail_signal"), "R1": (200, 300, "priority")}
    (tmp_path / "n.nod.xml").write_text(
        "<nodes>"
        + "".join(f'<node id="{k}" x="{x}" y="{y}" type="{t}"/>' for k, (x, y, t) in nodes.items())
        + "</nodes>"
    )
    roads = [(a, "C") for a in "NESW"] + [("C", a) for a in "NESW"]
    edges = "".join(f'<edge id="{a}{b}" from="{a}" to="{b}" numLanes="1" speed="13.9"/>' for a, b in roads)
    edges += '<edge id="rail0" from="R0" to="R" numLanes="1" speed="30" allow="rail"/>'
    edges += '<edge id="rail1" from="R" to="R1" numLanes="1" speed="30" allow="rail"/>'
    (tmp_path / "n.edg.xml").write_text(f"<edges>{edges}</edges>")
    (tmp_path / "n.con.xml").write_text("<connections/>")
    net = tmp_path / "n.net.xml"
    run_netconvert({k: tmp_path / f"n.{k[:3]}.xml" for k in ("nodes", "edges", "connections")}, net)
    assert 'tl="R"' in net.read_text() and '<tlLogic id="R"' not in net.read_text()
    assert list(read_network(net).junctions) == ["C"]
    routes = tmp_path / "n.rou.xml"
    routes.write_text('<routes><flow id="f" from="NC" to="CS" begin="0" end="100" period="5"/></routes>')
    env = marl_tsc.parallel_env(net=net, route_files=[routes], horizon=60)
    env.reset(seed=0)
    while env.agents:
        _, _, _, _, infos = env.step({"C": 0})
    assert env.possible_agents == ["C"] and infos["C"]["metrics"]["departed"] > 0
