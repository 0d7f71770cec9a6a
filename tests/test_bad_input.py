"""Bad input: every error names what was wrong and what was expected; nothing crashes SUMO."""

from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import pytest

import marl_tsc
from generators.netconvert import run_netconvert
from marl_tsc.files import json_object
from marl_tsc.scenario import is_config, resolve
from marl_tsc.topology import NetworkFileError
from tests.conftest import ROOT, SINGLE

ROUTES = [SINGLE / "P1.rou.xml"]


def test_missing_network_file(tmp_path):
    missing = tmp_path / "nope.net.xml"
    with pytest.raises(FileNotFoundError, match=r"nope\.net\.xml"):
        marl_tsc.parallel_env(net=missing, route_files=ROUTES)


def test_garbage_network_file(tmp_path):
    bad = tmp_path / "garbage.net.xml"
    bad.write_text("this is not a network")
    with pytest.raises(NetworkFileError, match=r"garbage.net.xml.*expected a SUMO .net.xml"):
        marl_tsc.parallel_env(net=bad, route_files=ROUTES)


def test_gzipped_network_and_routes_run_as_the_plain_files(tmp_path):
    """SUMO reads .net.xml.gz and .rou.xml.gz; so do marl_tsc's own readers (the same episode)."""
    packed = []
    for source in (SINGLE / "single.net.xml", ROUTES[0]):
        target = tmp_path / f"{source.name}.gz"
        target.write_bytes(gzip.compress(source.read_bytes()))
        packed.append(target)
    metrics = []
    for net, routes in ((SINGLE / "single.net.xml", ROUTES), (packed[0], [packed[1]])):
        env = marl_tsc.parallel_env(net=net, route_files=routes, horizon=120)
        env.reset(seed=2)
        while env.agents:
            _, _, _, _, infos = env.step({"C": 1})
        metrics.append(infos["C"]["metrics"])
    assert metrics[0] == metrics[1] and metrics[0]["departed"] > 0
    broken = tmp_path / "broken.net.xml.gz"
    broken.write_bytes(gzip.compress((SINGLE / "single.net.xml").read_bytes())[:200])
    with pytest.raises(NetworkFileError, match=r"broken.net.xml.gz is not well-formed XML"):
        marl_tsc.parallel_env(net=broken, route_files=ROUTES)


def test_truncated_network_file_does_not_kill_the_process(tmp_path):
    text = (SINGLE / "single.net.xml").read_text()
    bad = tmp_path / "truncated.net.xml"
    bad.write_text(text[: len(text) // 2])
    code = (
        "import marl_tsc, sys\n"
        f"try:\n    marl_tsc.parallel_env(net={str(bad)!r}, route_files=[{str(ROUTES[0])!r}]).reset()\n"
        "except ValueError as err:\n    print('refused:', err); sys.exit(0)\n"
        "sys.exit(3)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, (out.returncode, out.stderr)
    assert "truncated.net.xml" in out.stdout


def test_route_file_given_as_network(tmp_path):
    with pytest.raises(NetworkFileError, match=r"root element <routes>; expected a SUMO <net>"):
        marl_tsc.parallel_env(net=SINGLE / "P1.rou.xml", route_files=ROUTES)


def test_network_without_traffic_lights(tmp_path: Path):
    (tmp_path / "n.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0"/><node id="b" x="100" y="0" type="priority"/>'
        '<node id="c" x="200" y="0"/></nodes>'
    )
    (tmp_path / "n.edg.xml").write_text(
        '<edges><edge id="ab" from="a" to="b" numLanes="1"/>'
        '<edge id="bc" from="b" to="c" numLanes="1"/></edges>'
    )
    (tmp_path / "n.con.xml").write_text("<connections/>")
    plain = {
        k: tmp_path / f"n.{s}.xml" for k, s in (("nodes", "nod"), ("edges", "edg"), ("connections", "con"))
    }
    net = run_netconvert(plain, tmp_path / "n.net.xml")
    with pytest.raises(NetworkFileError, match="no traffic lights"):
        marl_tsc.parallel_env(net=net, route_files=ROUTES)


def test_unknown_demand_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown demand 'P9'.*\['P1', 'P2', 'P3', 'P4'\]"):
        marl_tsc.parallel_env(demand="P9")


def test_unknown_network_name():
    with pytest.raises(
        ValueError, match=r"unknown net .nowhere.; expected single, mixed .* a path to a .sumocfg or .net.xml"
    ):
        marl_tsc.parallel_env(net="nowhere")


def test_route_file_with_an_edge_the_network_lacks(tmp_path):
    routes = tmp_path / "bad.rou.xml"
    routes.write_text('<routes><route id="r" edges="N-C C-X"/></routes>')
    with pytest.raises(NetworkFileError, match=r"bad.rou.xml.*edge 'C-X'"):
        marl_tsc.parallel_env(net=SINGLE / "single.net.xml", route_files=[routes])


def test_a_nested_route_is_named_by_its_flow(tmp_path):
    routes = tmp_path / "bad.rou.xml"
    routes.write_text(
        '<routes><flow id="f1" begin="0" end="60" probability="0.1"><route edges="N-C C-X"/></flow></routes>'
    )
    with pytest.raises(NetworkFileError, match=r"flow 'f1' uses edge 'C-X'"):
        marl_tsc.parallel_env(net=SINGLE / "single.net.xml", route_files=[routes])


def test_a_route_through_an_unconnected_u_turn_is_named_before_the_run(tmp_path):
    routes = tmp_path / "uturn.rou.xml"
    routes.write_text('<routes><vehicle id="v0" depart="0"><route edges="N-C C-N"/></vehicle></routes>')
    with pytest.raises(NetworkFileError, match=r"vehicle 'v0' drives from edge 'N-C' to 'C-N' \(a U-turn\)"):
        marl_tsc.parallel_env(net=SINGLE / "single.net.xml", route_files=[routes])


def test_malformed_route_file(tmp_path):
    routes = tmp_path / "broken.rou.xml"
    routes.write_text("<routes><flow")
    with pytest.raises(NetworkFileError, match=r"broken.rou.xml.*expected a SUMO .rou.xml"):
        marl_tsc.parallel_env(net=SINGLE / "single.net.xml", route_files=[routes])


@pytest.mark.parametrize("action", [8, -1, 1.5, "2", None, True])
def test_action_outside_the_action_space(make_env, action):
    env = make_env(horizon=60)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="agent 'C'"):
        env.step({"C": action})


def test_missing_and_unknown_agents_in_actions(make_env):
    env = make_env(horizon=60)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing actions"):
        env.step({})
    with pytest.raises(ValueError, match="unknown agents"):
        env.step({"C": 0, "Z": 1})


def test_step_before_reset(make_env):
    with pytest.raises(RuntimeError, match="reset"):
        make_env().step({"C": 0})


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"delta": "10"}, TypeError, "option 'delta' must be an int"),
        ({"yellow": 2.5}, TypeError, "option 'yellow' must be an int"),
        ({"horizon": 0}, ValueError, "horizon >= 1"),
        ({"observation": "pixels"}, ValueError, r"unknown observation 'pixels'.*'queue'"),
        ({"reward": 3}, ValueError, r"unknown reward 3.*'queue_diff'"),
        ({"deltaa": 10}, TypeError, r"unknown env option\(s\) \['deltaa'\]"),
        ({"seed": "0"}, TypeError, "seed must be an int"),
        ({"sumo_args": [1]}, TypeError, "sumo_args"),
    ],
)
def test_options_of_the_wrong_type(options, error, message):
    with pytest.raises(error, match=message):
        marl_tsc.parallel_env(**options)


def test_program_phase_of_the_wrong_length_names_the_light(tmp_path):
    text = (SINGLE / "single.net.xml").read_text()
    start = text.index('state="', text.index("<tlLogic")) + len('state="')
    net = tmp_path / "short.net.xml"
    net.write_text(text[:start] + text[start + 2 :])  # first phase: two signals short
    with pytest.raises(NetworkFileError, match=r"traffic light 'C' has a phase state of 14 signals for 16"):
        marl_tsc.parallel_env(net=str(net), demand=None, route_files=[str(SINGLE / "P1.rou.xml")])


def test_a_json_argument_that_is_not_an_object_is_named():
    assert json_object("--options", '{"upstream": true}') == {"upstream": True}
    with pytest.raises(ValueError, match=r"--options: not JSON .*expected an object"):
        json_object("--options", "{upstream: true}")
    with pytest.raises(ValueError, match=r"--baseline-options: expected a JSON object, got '\[1\]'"):
        json_object("--baseline-options", "[1]")


def test_a_scenarios_folder_names_its_sumocfgs(tmp_path, monkeypatch):
    """``$MARL_TSC_SCENARIOS/NAME/NAME.sumocfg`` is ``net="NAME"``; a generated name still wins,
    and a name the folder lacks is refused naming the file looked for."""
    folder = tmp_path / "scenarios" / "tiny"
    folder.mkdir(parents=True)
    single = ROOT / "networks" / "single"
    (folder / "tiny.sumocfg").write_text(
        "<configuration><input>"
        f'<net-file value="{single / "single.net.xml"}"/><route-files value="{single / "P1.rou.xml"}"/>'
        '</input><time><begin value="0"/><end value="60"/></time></configuration>'
    )
    with pytest.raises(ValueError, match=r"unknown net 'tiny'.*set MARL_TSC_SCENARIOS"):
        resolve("tiny")
    monkeypatch.setenv("MARL_TSC_SCENARIOS", str(tmp_path / "scenarios"))
    scenario = resolve("tiny")
    assert scenario.net_file == single / "single.net.xml" and scenario.end == 60
    assert is_config("tiny") and not is_config("grid2x2") and resolve("grid2x2").name == "grid2x2/P1"
    with pytest.raises(ValueError, match=r"unknown net .other.*other/other.sumocfg does not exist"):
        resolve("other")
