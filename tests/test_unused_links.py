"""Traffic lights whose program has signal indices that no connection uses (valid SUMO, common in
OSM-derived networks): read, controlled, and those signals stay red."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

import marl_tsc
from marl_tsc.signal import program_phases
from marl_tsc.topology import NetworkFileError, read_network

UNUSED = 2  # signal indices 0 and 1 of the first light control nothing


def _grid_with_unused_indices(tmp_path, shift_links: int = UNUSED, extra_signals: int = UNUSED):
    """grid2x2 with the first light's connections moved up by ``shift_links`` link indices and
    ``extra_signals`` green signals put in front of its program's states."""
    base = marl_tsc.parallel_env(net="grid2x2", demand="P1")
    tree = ET.parse(base.scenario.net_file)
    root = tree.getroot()
    tls = sorted({c.get("tl") for c in root.iter("connection") if c.get("tl")})[0]
    for connection in root.iter("connection"):
        if connection.get("tl") == tls:
            connection.set("linkIndex", str(int(connection.get("linkIndex")) + shift_links))
    for logic in root.iter("tlLogic"):
        if logic.get("id") == tls:
            for phase in logic.iter("phase"):
                phase.set("state", "G" * extra_signals + phase.get("state"))
    net = tmp_path / "unused.net.xml"
    tree.write(net)
    return net, base.scenario.route_files, tls


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
@pytest.mark.parametrize("phases", ["auto", "program"])
def test_unused_signal_indices_are_read_and_stay_red(tmp_path, phases):
    net, routes, tls = _grid_with_unused_indices(tmp_path)
    junction = read_network(net).junctions[tls]
    assert junction.n_links == len(junction.links) + UNUSED
    assert sorted(junction.link_at) == list(range(UNUSED, junction.n_links))
    assert all(set(p.green) <= set(junction.link_at) for p in program_phases(junction))
    env = marl_tsc.parallel_env(net=net, route_files=routes, horizon=120, phases=phases)
    _, infos = env.reset(seed=0)
    shown = []
    step = env.simulation.step

    def recording_step():
        shown.append(env.simulation.signal_state(tls))
        return step()

    env.simulation.step = recording_step
    k = 0
    while env.agents:
        n = int(infos[tls]["action_mask"].sum())
        _, _, _, _, infos = env.step({a: k % 2 if a != tls else k % n for a in env.agents})
        k += 1
    assert len(shown) == 120 and {s[:UNUSED] for s in shown} == {"r" * UNUSED}
    assert len({s[UNUSED:] for s in shown}) > 1, "the light's used signals do change"
    assert infos[tls]["metrics"]["throughput"] > 0


def test_a_link_index_beyond_the_program_names_the_light(tmp_path):
    net, _, tls = _grid_with_unused_indices(tmp_path, shift_links=1, extra_signals=0)
    with pytest.raises(NetworkFileError, match=rf"{tls}.*linkIndex \d+, but its program's states have"):
        read_network(net)
