"""Timing ``fixed_step`` (RESCO's protocol): every step lasts delta seconds; a change shows the
yellow, then the program's all-red clearance if it has one, then the new green, inside the step.
Every light's shown state is read from SUMO each second and compared with the rule."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import marl_tsc
from marl_tsc.signal import all_red_seconds, transition_state
from marl_tsc.topology import read_network


def _record_shown_states(env) -> list[dict[str, str]]:
    """From now on, the state each light shows during every simulated second."""
    sim = env.simulation
    seconds: list[dict[str, str]] = []
    step = sim.step

    def recording_step():
        seconds.append({tls: sim.signal_state(tls) for tls in env.possible_agents})
        return step()

    sim.step = recording_step
    return seconds


def _check_episode(env, all_red: int, seed: int = 0) -> int:
    """Random valid actions for one episode; every second of every light checked. Returns the
    number of phase changes seen."""
    rng = np.random.default_rng(seed)
    delta, yellow = env.options.delta, env.options.yellow
    _, infos = env.reset(seed=seed)
    shown = _record_shown_states(env)
    changes = 0
    while env.agents:
        before = {a: infos[a]["phase"] for a in env.agents}
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        start, time = len(shown), infos[env.agents[0]]["time"]
        _, _, _, truncations, infos = env.step(actions)
        seconds = shown[start:]
        ended = all(truncations.values())
        assert len(seconds) == delta or (ended and len(seconds) <= delta), "a step lasts delta seconds"
        assert infos[next(iter(infos))]["time"] == time + len(seconds)
        for agent, action in actions.items():
            n_links = env.network.junctions[agent].n_links
            old, new = env.phases[agent][before[agent]], env.phases[agent][action]
            if action == before[agent]:
                expected = [new.state(n_links)] * delta
            else:
                changes += 1
                amber = transition_state(old, new, n_links)
                expected = (
                    [amber] * yellow
                    + [amber.replace("y", "r")] * all_red
                    + [new.state(n_links)] * (delta - yellow - all_red)
                )
            assert [s[agent] for s in seconds] == expected[: len(seconds)], (agent, before[agent], action)
    env.close()
    return changes


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
def test_fixed_steps_show_yellow_inside_a_constant_step():
    env = marl_tsc.parallel_env(net="grid2x2", demand="P1", horizon=205, timing="fixed_step")
    assert set(env.all_red.values()) == {0}
    assert _check_episode(env, all_red=0) > 20  # random actions change phases often


def _with_all_red(tmp_path, seconds: int):
    """grid2x2 with an all-red phase after every yellow of every program (valid SUMO)."""
    base = marl_tsc.parallel_env(net="grid2x2", demand="P1")
    tree = ET.parse(base.scenario.net_file)
    for logic in tree.getroot().iter("tlLogic"):
        phases = list(logic.iter("phase"))
        for phase in reversed(phases):
            if "y" in phase.get("state"):
                red = ET.Element("phase", duration=str(seconds), state="r" * len(phase.get("state")))
                logic.insert(list(logic).index(phase) + 1, red)
    net = tmp_path / "allred.net.xml"
    tree.write(net)
    return net, base.scenario.route_files


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
def test_fixed_steps_show_the_programs_all_red_clearance(tmp_path):
    net, routes = _with_all_red(tmp_path, 2)
    assert {all_red_seconds(j) for j in read_network(net).junctions.values()} == {2}
    env = marl_tsc.parallel_env(net=net, route_files=routes, horizon=200, timing="fixed_step")
    assert set(env.all_red.values()) == {2}
    assert _check_episode(env, all_red=2, seed=3) > 20
    paper = marl_tsc.parallel_env(net=net, route_files=routes, horizon=200)
    assert set(paper.all_red.values()) == {0}, "the paper's timing has no clearance"


def test_fixed_steps_need_room_for_the_yellow_and_the_all_red(tmp_path):
    with pytest.raises(ValueError, match="delta > yellow"):
        marl_tsc.parallel_env(net="grid2x2", demand="P1", timing="fixed_step", delta=3, yellow=3)
    net, routes = _with_all_red(tmp_path, 4)
    with pytest.raises(ValueError, match=r"'.*' has a 4-s all-red phase.*delta=6, yellow=2"):
        marl_tsc.parallel_env(net=net, route_files=routes, timing="fixed_step", delta=6, yellow=2)
    with pytest.raises(ValueError, match="unknown timing 'resco'"):
        marl_tsc.parallel_env(net="grid2x2", demand="P1", timing="resco")
