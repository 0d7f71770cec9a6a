"""Baselines: every controller on the real paper intersection, and their decision rules."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from generators.demand import Flow, write_routes
from marl_tsc.controllers import BASELINES, ControllerError, make_controller
from marl_tsc.controllers.programs import RING, FixedTime, webster_splits
from marl_tsc.env import TrafficSignalEnv
from marl_tsc.episode import run_episode
from marl_tsc.routes import demand_changes, link_rates
from marl_tsc.scenario import resolve
from marl_tsc.signal import paper_phases
from marl_tsc.sim import LaneReading, Simulation
from marl_tsc.topology import read_network
from tests.conftest import SINGLE, two_standing_pairs


def _env_for(name, make_env, demand="P1", route_files=None, **options):
    scenario = resolve("single", demand, route_files)
    controller = make_controller(name)
    extra = controller.env_options(scenario, read_network(scenario.net_file), options)
    env = make_env(demand=demand, route_files=route_files, **options, **extra)
    return env, controller


@pytest.mark.parametrize("name", list(BASELINES))
def test_every_controller_runs_an_episode(name, make_env):
    env, controller = _env_for(name, make_env, horizon=300)
    metrics = run_episode(env, controller, seed=2)
    assert metrics["seconds"] == 300
    assert metrics["throughput"] > 50
    assert metrics["avg_queue"] >= 0 and metrics["teleports"] == 0


def test_fixed_time_splits_are_proportional_to_the_served_rates():
    network = read_network(SINGLE / "single.net.xml")
    plan = FixedTime().plan(network, (SINGLE / "P3.rou.xml",))["C"]
    # P3: NS through critical lane N-C_0 = 0.1/2 + 0.01; NS left 0.08; EW the same as NS
    assert plan["flow_ratios"] == pytest.approx([0.16, 0.12, 0.16, 0.12])
    lost = 4 * 3
    assert plan["cycle"] == round((1.5 * lost + 5) / (1 - 0.56))
    assert sum(plan["greens"]) == plan["cycle"] - lost
    exact = np.array(plan["flow_ratios"]) / 0.56 * (plan["cycle"] - lost)
    assert np.all(np.abs(np.array(plan["greens"]) - exact) < 1.0)


def test_time_of_day_plans_follow_p4s_periods_and_sumo_switches_them():
    network = read_network(SINGLE / "single.net.xml")
    routes = (SINGLE / "P4.rou.xml",)
    assert demand_changes(routes, 1800) == [600.0, 1200.0]
    periods = FixedTime(time_of_day=True).period_plans(network, routes, 3, 1800)
    assert [start for start, _ in periods] == [0.0, 600.0, 1200.0]
    ratios = [plans["C"]["flow_ratios"] for _, plans in periods]
    mean = FixedTime().plan(network, routes)["C"]["flow_ratios"]
    assert ratios[0] != ratios[1] != ratios[2]
    assert ratios[0] != mean
    whole = link_rates(network, routes, 1800)
    thirds = [link_rates(network, routes, end, start) for start, end in ((0, 600), (600, 1200), (1200, 1800))]
    assert {k: np.mean([t[k] for t in thirds]) for k in whole} == pytest.approx(whole)  # rates are linear
    # P4's peaks (W through 0-600 s, E through 1200-1800 s) get a longer EW_through green
    # (ring position 3) than the mean plan gives it; the calm middle period does not
    mean_green = FixedTime().plan(network, routes)["C"]["greens"][3]
    assert [plans["C"]["greens"][3] > mean_green for _, plans in periods] == [True, False, True]
    env = TrafficSignalEnv(net="single", demand="P4", horizon=1300)
    options = FixedTime(time_of_day=True).env_options(env.scenario, env.network, {})
    env = TrafficSignalEnv(net="single", demand="P4", horizon=1300, **options)
    env.reset(seed=1)
    programs = {}
    while env.agents:
        programs.setdefault(env.simulation.api.trafficlight.getProgram("C"), env.simulation.time())
        env.step({"C": 0})
    assert list(programs) == ["marl_tsc", "marl_tsc_1", "marl_tsc_2"]
    assert 600 < programs["marl_tsc_1"] <= 610 and 1200 < programs["marl_tsc_2"] <= 1210
    # constant demand: one period, the same program as without time of day
    p1 = TrafficSignalEnv(net="single", demand="P1")
    assert FixedTime(time_of_day=True).env_options(p1.scenario, p1.network, {}) == FixedTime().env_options(
        p1.scenario, p1.network, {}
    )


def test_webster_split_respects_min_green_and_bounds():
    cycle, greens = webster_splits([0.01, 0.01, 0.3, 0.3], yellow=3, min_green=5, cycle_bounds=(30, 120))
    assert greens[:2] == [5.0, 5.0] and abs(greens[2] - greens[3]) <= 1  # whole seconds
    assert sum(greens) == cycle - 12
    cycle, _ = webster_splits([0.4, 0.3, 0.2, 0.2], yellow=3, min_green=5, cycle_bounds=(30, 120))
    assert cycle == 120.0  # oversaturated: the longest cycle


def _green_seconds(make_env, monkeypatch, name, routes):
    env, controller = _env_for(name, make_env, route_files=[routes], horizon=900)
    shown: list[str] = []
    original = Simulation.step

    def step(self):
        reading = original(self)
        shown.append(self.signal_state("C"))
        return reading

    monkeypatch.setattr(Simulation, "step", step)
    run_episode(env, controller, seed=1)
    phases = {p.name: p.state(16) for p in env.phases["C"]}
    return {name: shown.count(phases[name]) for name in RING}, len(set(shown))


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
@pytest.mark.parametrize("name", ["actuated", "delay_based"])
def test_sumo_programs_switch_and_starve_an_empty_approach(name, make_env, monkeypatch, tmp_path):
    flows = [
        Flow("E_s", ("E-C", "C-W"), 0.15, 0, 1800),
        Flow("W_s", ("W-C", "C-E"), 0.15, 0, 1800),
        Flow("N_s", ("N-C", "C-S"), 0.01, 0, 1800),
    ]
    routes = write_routes(tmp_path / "ew.rou.xml", flows)
    green, distinct = _green_seconds(make_env, monkeypatch, name, routes)
    assert distinct >= 8  # four greens and four yellows were shown
    assert green["EW_through"] > 2 * green["NS_through"]
    assert green["EW_left"] < green["EW_through"]


def _probe(env, vehicles, halting, phase=0):
    n = len(env.layout.lanes)
    reading = LaneReading(0.0, np.asarray(halting, int), np.asarray(vehicles, int))
    probe = SimpleNamespace(
        layout=env.layout,
        phases=env.phases,
        network=env.network,
        possible_agents=env.possible_agents,
        reading=reading,
    )
    assert len(vehicles) == n
    return probe, {"C": {"phase": phase, "action_mask": np.ones(8, np.int8)}}


def _lane_vector(env, values):
    vector = np.zeros(len(env.layout.lanes), int)
    for lane, value in values.items():
        vector[env.layout.lanes.index(lane)] = value
    return vector


def test_max_pressure_picks_the_phase_with_most_pressure(make_env):
    env = make_env()
    controller = make_controller("max_pressure")
    # many vehicles on the west left lane, and the west through lanes blocked downstream
    vehicles = _lane_vector(env, {"W-C_2": 8, "E-C_2": 2, "W-C_0": 6, "W-C_1": 6, "C-E_0": 10, "C-E_1": 10})
    probe, infos = _probe(env, vehicles, vehicles)
    controller.reset(probe, 0)
    assert controller.act({"C": None}, infos) == {"C": 3}  # EW_left: 8 + 2
    # with nothing downstream, the west approach as a whole has the most pressure
    vehicles = _lane_vector(env, {"W-C_2": 8, "E-C_2": 2, "W-C_0": 6, "W-C_1": 6})
    probe, infos = _probe(env, vehicles, vehicles)
    controller.reset(probe, 0)
    assert controller.act({"C": None}, infos) == {"C": 7}  # W_all: 6 + 6 (+6 right) + 8


def test_longest_queue_first_picks_the_longest_served_queue(make_env):
    env = make_env()
    controller = make_controller("lqf")
    halting = _lane_vector(env, {"N-C_0": 3, "N-C_1": 4, "S-C_1": 2, "E-C_2": 5, "W-C_2": 1})
    probe, infos = _probe(env, halting, halting, phase=1)
    controller.reset(probe, 0)
    assert controller.act({"C": None}, infos) == {"C": 0}  # NS_through: 3 + 4 + 2 = 9
    halting = _lane_vector(env, {"N-C_0": 3, "E-C_2": 5, "W-C_2": 4})
    probe, infos = _probe(env, halting, halting, phase=1)
    controller.reset(probe, 0)
    assert controller.act({"C": None}, infos) == {"C": 3}  # EW_left: 9
    # a tie with the current phase keeps it (no needless yellow)
    halting = _lane_vector(env, {"E-C_0": 4, "N-C_2": 2, "S-C_2": 2})
    probe, infos = _probe(env, halting, halting, phase=1)
    controller.reset(probe, 0)
    assert controller.act({"C": None}, infos) == {"C": 1}


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
def test_identical_seeds_give_identical_arrivals_across_controllers(make_env, monkeypatch):
    loaded: list[list[str]] = []
    original = Simulation.step

    def step(self):
        reading = original(self)
        loaded[-1].append(",".join(self.api.simulation.getLoadedIDList()))
        return reading

    monkeypatch.setattr(Simulation, "step", step)
    for name in ("random", "delay_based", "max_pressure"):
        env, controller = _env_for(name, make_env, horizon=600)
        loaded.append([])
        run_episode(env, controller, seed=42)
    assert loaded[0] == loaded[1] == loaded[2]
    env, controller = _env_for("random", make_env, horizon=600)
    loaded.append([])
    run_episode(env, controller, seed=43)
    assert loaded[3] != loaded[0]


def test_unknown_controller_and_option_are_named():
    with pytest.raises(ControllerError, match=r"unknown controller 'sotl'.*'max_pressure'"):
        make_controller("sotl")
    with pytest.raises(ControllerError, match=r"no option\(s\) \['max_gapp'\].*'max_gap'"):
        make_controller("actuated", max_gapp=3)


def test_random_controller_is_seeded(make_env):
    results = []
    for seed in (5, 5, 6):
        env, controller = _env_for("random", make_env, horizon=300)
        results.append(run_episode(env, controller, seed=seed))
    assert results[0] == results[1]
    assert results[0] != results[2]


@pytest.mark.parametrize(("weighting", "expected"), [("link", 0), ("movement", 2), ("lane", 2)])
def test_max_pressure_weighting_of_shared_lanes(make_env, weighting, expected):
    """4 vehicles on each shared through+right lane (N, S) and 5 on each left lane: counted per
    link, the shared lanes count twice (NS_through 16 > NS_left 10); per movement or per lane
    each lane counts once (NS_through 8 < NS_left 10)."""
    env = make_env()
    controller = make_controller("max_pressure", weighting=weighting)
    vehicles = _lane_vector(env, {"N-C_0": 4, "S-C_0": 4, "N-C_2": 5, "S-C_2": 5})
    probe, infos = _probe(env, vehicles, vehicles, phase=1)
    controller.reset(probe, 0)
    assert controller.act({"C": None}, infos) == {"C": expected}
    with pytest.raises(ControllerError, match="unknown weighting 'queue'"):
        make_controller("max_pressure", weighting="queue")


@pytest.mark.parametrize("name", ["fixed", "actuated", "delay_based"])
def test_split_ring_serves_one_approach_at_a_time(name):
    scenario = resolve("single", "P3")
    network = read_network(scenario.net_file)
    extra = make_controller(name, ring="split").env_options(scenario, network, {})
    junction = network.junctions["C"]
    by_name = {p.name: p.state(junction.n_links) for p in paper_phases(junction)}
    text = Path(extra["additional_files"][0]).read_text()
    greens = [by_name[n] for n in ("N_all", "E_all", "S_all", "W_all")]
    assert all(f'state="{s}"' in text for s in greens)
    assert f'state="{by_name["NS_through"]}"' not in text
    with pytest.raises(ControllerError, match="unknown ring 'spiral'"):
        make_controller(name, ring="spiral")


def test_max_wave_counts_vehicles_within_its_range_and_the_current_phase_wins_ties(tmp_path, make_env):
    """Two vehicles stand 10-20 m before the east stop line, two others 130-140 m before the
    north one (150-m lanes, no other traffic). Within 50 m only the east ones count: the EW phase
    wins; over the whole lane it is 2 against 2 and the current phase (NS) stays; a minimum green
    keeps the current phase too."""
    env, infos = two_standing_pairs(tmp_path, make_env)
    assert infos["C"]["phase"] == 0  # NS_through
    phases = [p.name for p in env.phases["C"]]
    assert phases[:2] == ["NS_through", "EW_through"]

    def choice(**options):
        controller = make_controller("max_wave", **options)
        controller.check(env)
        controller.reset(env, 0)
        return controller.act({"C": None}, infos)["C"]

    assert choice(range_m=50) == 1  # only the east pair lies within 50 m of its stop line
    assert choice(range_m=None) == 0  # 2 against 2: the current phase wins the tie
    assert choice(range_m=50, min_green=30) == 0  # green for 0 s of its 30
    with pytest.raises(ControllerError, match="range_m must be metres > 0"):
        make_controller("max_wave", range_m=0)


def test_max_wave_reads_only_the_lanes_its_phases_serve(tmp_path, make_env, monkeypatch):
    """The range count is a TraCI call per vehicle; max_wave asks for its junctions' incoming
    lanes only, not the outgoing lanes the env also watches."""
    env, infos = two_standing_pairs(tmp_path, make_env)
    asked = []
    count = env.simulation.vehicles_near_end
    monkeypatch.setattr(
        env.simulation, "vehicles_near_end", lambda m, only=None: asked.append(only) or count(m, only)
    )
    controller = make_controller("max_wave", range_m=50)
    controller.reset(env, 0)
    assert controller.act({"C": None}, infos)["C"] == 1
    incoming = env.layout.lanes[: env.layout.n_incoming]
    assert [env.layout.lanes[i] for i in asked[0]] == list(incoming)
    assert len(incoming) < len(env.layout.lanes)
