"""The paper intersection: Fig. 1 and Table I, read back from the generated SUMO files."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from generators import paper
from marl_tsc.signal import conflicts, paper_phases
from marl_tsc.topology import LEFT, RIGHT, THROUGH, read_network
from tests.conftest import SINGLE


@pytest.fixture(scope="module")
def network():
    return read_network(SINGLE / "single.net.xml")


def test_one_signalised_junction_with_twelve_incoming_lanes_of_150_m(network):
    assert list(network.junctions) == ["C"]
    junction = network.junctions["C"]
    assert junction.incoming_lanes == tuple(f"{a}-C_{i}" for a in "NESW" for i in range(3))
    for lane in junction.incoming_lanes + junction.outgoing_lanes:
        assert network.lanes[lane].length == pytest.approx(150.0)
        assert network.lanes[lane].speed == pytest.approx(13.42)
    assert len(junction.outgoing_lanes) == 12


def test_lane_movements_follow_fig_1(network):
    junction = network.junctions["C"]
    by_lane: dict[str, set[str]] = {}
    for link in junction.links:
        by_lane.setdefault(link.from_lane, set()).add(link.turn)
    for approach in "NESW":
        assert by_lane[f"{approach}-C_0"] == {THROUGH, RIGHT}
        assert by_lane[f"{approach}-C_1"] == {THROUGH}
        assert by_lane[f"{approach}-C_2"] == {LEFT}
    assert all(link.to_edge != link.from_edge[::-1] for link in junction.links)  # no U-turns
    assert {link.turn for link in junction.links} == {THROUGH, LEFT, RIGHT}


def test_every_phase_is_conflict_free_by_the_networks_own_foe_table(network):
    junction = network.junctions["C"]
    phases = paper_phases(junction)
    assert len(phases) == 8
    assert len({p.green for p in phases}) == 8
    # the foe table is real: through movements of crossing approaches conflict
    n_through = {lk.index for lk in junction.links if lk.approach == "N" and lk.turn == THROUGH}
    e_through = {lk.index for lk in junction.links if lk.approach == "E" and lk.turn == THROUGH}
    assert all(junction.foes[i] & e_through for i in n_through)
    for phase in phases:
        assert conflicts(phase, junction) == [], phase.name


def test_right_turns_move_with_their_through_movement(network):
    junction = network.junctions["C"]
    for phase in paper_phases(junction):
        for link in junction.links:
            if link.turn == RIGHT:
                through = {
                    lk.index for lk in junction.links if lk.approach == link.approach and lk.turn == THROUGH
                }
                assert (link.index in phase.green) == bool(through & phase.green), phase.name


def test_vehicle_type_is_table_i():
    for pattern in paper.PATTERNS:
        vtype = ET.parse(SINGLE / f"{pattern}.rou.xml").getroot().find("vType")
        assert vtype.attrib["length"] == "5"
        assert vtype.attrib["minGap"] == "2.5"
        assert vtype.attrib["maxSpeed"] == "13.42"
        assert vtype.attrib["accel"] == "2.6"
        assert vtype.attrib["decel"] == "4.5"
        assert vtype.attrib["carFollowModel"] == "Krauss"


def test_committed_files_are_what_the_generator_writes(tmp_path: Path):
    paper.build(tmp_path)
    names = ["single.net.xml", "single.nod.xml", "single.edg.xml", "single.con.xml"]
    names += [f"{p}.rou.xml" for p in paper.PATTERNS]
    for name in names:
        assert (tmp_path / name).read_bytes() == (SINGLE / name).read_bytes(), name


def test_table_iii_rates_are_in_the_route_files():
    flows = {f.get("id"): f for f in ET.parse(SINGLE / "P3.rou.xml").getroot().iter("flow")}
    assert flows["N_s"].get("probability") == "0.1"
    assert flows["N_l"].get("probability") == "0.08"
    assert flows["S_s"].get("probability") == "0.05"
    assert flows["W_l"].get("probability") == "0.025"
    assert flows["E_r"].get("probability") == "0.01"
    assert flows["N_s"].find("route").get("edges") == "N-C C-S"
    assert flows["N_l"].find("route").get("edges") == "N-C C-E"  # southbound turning left: east
    assert flows["N_r"].find("route").get("edges") == "N-C C-W"
