"""Generated networks: counts, conflict-free phases, determinism, names, demand."""

from __future__ import annotations

import pytest

from generators import layouts
from generators.named import cached_scenario, layout, write_out
from generators.netconvert import build_network
from generators.network_demand import network_flows
from marl_tsc.signal import conflicts, paper_phases
from marl_tsc.topology import read_network


@pytest.mark.parametrize(("name", "junctions", "fringes"), [("grid2x2", 4, 8), ("arterial3", 3, 8)])
def test_junction_lane_and_light_counts(name, junctions, fringes, tmp_path):
    net = build_network(layout(name), tmp_path, name)
    network = read_network(net)
    assert len(network.junctions) == junctions
    nodes = [n for n in network.nodes if not n.startswith(":")]
    assert len(nodes) - junctions == fringes
    assert len(network.edges) == 2 * len(layout(name).edges)  # every road both ways
    assert len(network.lanes) == 3 * len(network.edges)
    for junction in network.junctions.values():
        assert len(junction.incoming_lanes) == 12 and junction.n_links == 16
        for lane in junction.incoming_lanes:
            assert network.lanes[lane].length == pytest.approx(150.0)


@pytest.mark.parametrize("name", ["grid2x2", "arterial3"])
def test_every_junctions_phases_are_conflict_free(name):
    net, _ = cached_scenario(name, "P1")
    for junction in read_network(net).junctions.values():
        phases = paper_phases(junction)
        assert len(phases) == 8
        assert all(conflicts(phase, junction) == [] for phase in phases), junction.id


def test_same_parameters_same_files(tmp_path):
    a = write_out("grid2x2", tmp_path / "a")
    b = write_out("grid2x2", tmp_path / "b")
    for key in a:
        assert a[key].read_bytes() == b[key].read_bytes(), key
    road = layouts.RoadSpec(length=100.0)
    c = build_network(layout("grid2x2", road), tmp_path / "c", "grid2x2")
    assert c.read_bytes() != a["net"].read_bytes()
    assert read_network(c).lanes["J0_0-J0_1_0"].length == pytest.approx(100.0)


@pytest.mark.parametrize("bad", ["grid0x3", "gridAxB", "arterial-1", "arterial0", "grid3", "lattice"])
def test_malformed_names_list_the_accepted_forms(bad):
    with pytest.raises(ValueError, match=r"malformed network name .*forms: single, mixed .*, arterialN"):
        layout(bad)


def test_impossible_road_parameters():
    with pytest.raises(ValueError, match="length must be > 0"):
        layouts.RoadSpec(length=-5)
    with pytest.raises(ValueError, match="3 lanes per direction"):
        layouts.RoadSpec(lanes=2)


def test_network_demand_turns_once_and_uses_table_iii():
    graph = layout("arterial3")
    flows = {f.id: f for f in network_flows(graph, "P1")}
    assert flows["W0_s"].rate == 0.1 and flows["N0_s"].rate == 0.05  # E-W is the major road
    assert flows["W0_s"].edges == ("W0-J0_0", "J0_0-J0_1", "J0_1-J0_2", "J0_2-E0")
    assert flows["N1_l"].edges == ("N1-J0_1", "J0_1-J0_2", "J0_2-E0")  # southbound turning left: east
    assert flows["S2_r"].edges == ("S2-J0_2", "J0_2-E0")
    p4 = {f.id: f for f in network_flows(graph, "P4")}
    assert (p4["W0_s_0"].end, p4["W0_s_1"].begin) == (600.0, 600.0)
