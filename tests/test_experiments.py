"""The experiment scripts run end to end in tiny configurations (they are benchmarks, not tests:
only that they run and write their tables is checked here)."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ABLATION_CITIES, COLOGNE3, NO_SCENARIOS, ROOT


def _run(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def _tiny_config(folder: Path) -> Path:
    """A .sumocfg of the paper intersection under P1 for 60 s, written in ``folder``."""
    config = folder / "tiny.sumocfg"
    single = ROOT / "networks" / "single"
    config.write_text(
        "<configuration><input>"
        f'<net-file value="{single / "single.net.xml"}"/><route-files value="{single / "P1.rou.xml"}"/>'
        '</input><time><begin value="0"/><end value="60"/></time></configuration>'
    )
    return config


def test_speed_benchmark_runs_tiny(tmp_path):
    stdout = _run(
        "-m",
        "experiments.speed",
        "--nets",
        "single",
        "grid2x2",
        "--horizon",
        "60",
        "--repeats",
        "1",
        "--out",
        str(tmp_path),
    )
    assert "| single | 1 |" in stdout and "| grid2x2 | 4 |" in stdout
    assert (tmp_path / "speed.csv").exists()


def test_ablation_runs_tiny(tmp_path):
    stdout = _run(
        "-m",
        "experiments.ablation",
        "--out",
        str(tmp_path),
        "--episodes",
        "1",
        "--seeds",
        "0",
        "--runs",
        "1",
        "--horizon",
        "60",
        "--workers",
        "1",
        "--variant",
        "paper:",
        "--variant",
        "adam: optimizer=adam learning_rate=0.001",
    )
    assert "| paper |" in stdout and "| adam |" in stdout
    assert (tmp_path / "ablation.md").exists()


def test_speed_benchmark_times_sumo_rl_when_installed(tmp_path):
    import importlib.util

    import pytest

    if importlib.util.find_spec("sumo_rl") is None:
        pytest.skip("sumo-rl is not installed in this environment")
    stdout = _run(
        "-m",
        "experiments.speed",
        *("--nets", "grid2x2", "--horizon", "60", "--repeats", "1", "--delta", "5", "--sumo-rl"),
        *("--out", str(tmp_path)),
    )
    assert "| grid2x2 | 4 |" in stdout and "sumo-rl sim-s/s" in stdout


def test_training_speed_runs_tiny(tmp_path):
    stdout = _run(
        "-m",
        "experiments.training_speed",
        *("--net", "single", "--episodes", "1", "--horizon", "60", "--actors", "0", "1", "--overlap"),
        *("--out", str(tmp_path)),
    )
    assert "| 0 | no | 1 |" in stdout and "| 1 | no | 1 |" in stdout and "| 1 | yes | 1 |" in stdout
    with (tmp_path / "training_speed.csv").open() as handle:
        shares = [float(row["sumo_fraction"]) for row in csv.DictReader(handle)]
    assert len(shares) == 3 and all(0 < share < 1 for share in shares), shares  # measured in actors too


def test_checkpoint_bytes_runs_tiny():
    argv = ["--obs-dim", "20", "--agents", "2", "--buffer", "4000", "--steps", "50", "--episodes", "4"]
    stdout = _run("-m", "experiments.checkpoint_bytes", *argv)
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in stdout.splitlines()
            if line.startswith(("| inline |", "| segments |"))}  # fmt: skip
    assert set(rows) == {"inline", "segments"}, stdout  # both restored the same memory
    assert float(rows["segments"][0]) < float(rows["inline"][0]), stdout  # fewer bytes written


def test_bytes_written_counts_what_the_command_and_its_children_write(tmp_path):
    target = tmp_path / "two_megabytes"
    write = f"open({str(target)!r}, 'wb').write(bytes(2_000_000))"
    child = f"import subprocess, sys; subprocess.run([sys.executable, '-c', {write!r}])"
    stdout = _run("-m", "experiments.bytes_written", "--", sys.executable, "-c", child)
    wchar = float(stdout.split("wchar ")[1].split(" GB")[0])
    assert target.stat().st_size == 2_000_000 and 0.002 <= wchar < 0.01, stdout  # the grandchild's bytes
    assert "exit status 0" in stdout


@pytest.fixture(scope="module")
def replication(tmp_path_factory) -> Path:
    """One quick replication of training seed 0, for the studies that read one."""
    from marl_tsc import replicate

    out = tmp_path_factory.mktemp("replication")
    assert (
        replicate.main(["--quick", "--seeds", "0", "--out", str(out), "--no-progress", "--workers", "1"]) == 0
    )
    return out


@pytest.mark.xdist_group("experiments_replication")  # one worker: the fixture runs once
def test_seed_sweep_and_preset_comparison_run_tiny(tmp_path, replication):
    for preset in ("paper", "robust"):
        config = tmp_path / f"{preset}.toml"
        config.write_text(
            f'nets = ["single"]\ndemands = ["P1"]\ncontrollers = ["max_pressure", "dqn"]\n'
            f'train_seeds = [0, 1]\npreset = "{preset}"\nepisodes = 1\nruns = 1\n[env]\nhorizon = 60\n'
        )
        _run(
            "-m",
            "marl_tsc.sweep",
            str(config),
            "--out",
            str(tmp_path / preset),
            "--workers",
            "1",
            "--no-progress",
        )
        assert (tmp_path / preset / "over_seeds.csv").exists()
    stdout = _run(
        "-m", "experiments.compare_presets", str(tmp_path / "paper"), str(tmp_path / "robust"),
        "--out", str(tmp_path / "presets.md"),
    )  # fmt: skip
    assert (
        "| single__P1 | DQN, preset paper | 2 |" in stdout
        and "| single__P1 | DQN, preset robust | 2 |" in stdout
    )
    assert "paper's DQN (Table IV) | - | 0.72 | 9.35" in stdout
    from marl_tsc import replicate

    out = tmp_path / "replication"
    shutil.copytree(replication, out)  # the same replication: it resumes, and adds the comparison
    compare = ["--compare", str(tmp_path / "paper"), str(tmp_path / "robust")]
    args = ["--quick", "--seeds", "0", "--out", str(out), "--no-progress", "--workers", "1", *compare]
    assert replicate.main(args) == 0
    assert (out / "eval" / "episodes.csv").read_text() == (replication / "eval" / "episodes.csv").read_text()
    report = (out / "report.md").read_text()
    assert "Ours: mean over 2 runs, 95% CI half-widths in brackets" in report  # one training seed
    assert "## Presets side by side, over training seeds" in report
    assert "| single__P1 | DQN, preset robust | 2 |" in report
    assert replicate.main(["--quick", "--out", str(out), "--compare", str(tmp_path / "nowhere")]) == 2


def test_every_committed_sweep_and_preset_loads():
    from marl_tsc.presets import load_preset
    from marl_tsc.sweep import load_sweep

    sweeps = sorted((ROOT / "experiments" / "sweeps").glob("*.toml"))
    assert len(sweeps) >= 5
    for path in sweeps:
        config = load_sweep(path)
        assert config.nets and config.preset, path
    robust = load_preset("robust")
    assert robust.env["observation"] == "queue_moving_phase" and robust.validate_every > 0
    # the sweeps that document numbers measured before ablation round 3 pin that observation
    pinned = ["seeds_robust.toml", "seeds_robust_p2p4.toml", "seeds_grid3x3_queue.toml"]
    assert all(
        load_sweep(ROOT / "experiments" / "sweeps" / name).env == {"observation": "queue"} for name in pinned
    )


@pytest.mark.xdist_group("experiments_replication")
def test_baseline_tuning_and_the_tuned_comparison_run_tiny(tmp_path, replication):
    stdout = _run(
        "-m", "experiments.tune_baselines", "--out", str(tmp_path / "tune"), "--runs", "1",
        "--patterns", "P1", "--only", "max_pressure", "lqf",
    )  # fmt: skip
    assert "| P1 | max_pressure |" in stdout and (tmp_path / "tune" / "tuned.json").exists()
    stdout = _run(
        "-m", "experiments.tuned_comparison", "--replication", str(replication), "--tuned",
        str(tmp_path / "tune" / "tuned.json"), "--runs", "1", "--out", str(tmp_path / "cmp"),
    )  # fmt: skip
    assert "| P1 | max_pressure_tuned | waiting_time | " in stdout


@pytest.mark.skipif(not COLOGNE3.is_file(), reason=NO_SCENARIOS)
def test_junction_deadlock_census_names_the_ring_and_the_order_of_watched_vehicles():
    """Tuned lqf on evaluation seed 100005: the ring of docs/cities.md ("Junction deadlocks"),
    with 82062_389_0 back on -241660955#16 before 172377_426_0."""
    stdout = _run(
        "-m", "experiments.junction_deadlock", "--net", str(COLOGNE3),
        "--preset", str(ABLATION_CITIES / "resco_unblock_id.toml"), "--controller", "lqf",
        "--options", '{"upstream": true}', "--seed", "100005", "--census",
        "--every", "60", "--watch", "82062_389_0=-241660955#16", "--watch", "172377_426_0=-241660955#16",
    )  # fmt: skip
    assert "1 of 1 runs with a ring" in stdout and "'82062_389_0': 1" in stdout
    assert "82062_389_0 before 172377_426_0: 1 runs, with a ring" in stdout


@pytest.mark.skipif(not COLOGNE3.is_file(), reason=NO_SCENARIOS)
def test_junction_deadlock_lists_the_ring_the_env_broke():
    """Under ``resco_city_release`` the same ring is broken by one move (tests/test_deadlock.py):
    147505_416_0 onto lane 0 of -241660955#12, which leads on to -241660955#10 of its route."""
    stdout = _run(
        "-m", "experiments.junction_deadlock", "--net", str(COLOGNE3),
        "--preset", str(ABLATION_CITIES / "resco_city_release.toml"), "--controller", "lqf",
        "--options", '{"upstream": true}', "--seed", "100005", "--census",
    )  # fmt: skip
    assert "1 rings broken, 1 onto a lane leading on along the route" in stdout
    # the env broke it at 27180 s, before this script's check at 27300 s: the run still counts
    assert "1 of 1 runs with a ring (1 broken by the env before a check here saw them)" in stdout
    assert "147505_416_0 moved from" in stdout and "to -241660955#12_0 (leads on)" in stdout


def test_env_profile_splits_a_step_into_parts(tmp_path):
    stdout = _run("-m", "experiments.env_profile", "--nets", "single", "--horizon", "60", "--episodes", "2")
    shares = {
        line.split("|")[1].strip(): float(line.split("(")[1].split("%")[0])
        for line in stdout.splitlines()
        if line.startswith("| ") and "%" in line
    }
    assert {"SUMO step", "per-second reads", "lane reads", "rest"} <= set(shares), stdout
    assert 95 <= sum(shares.values()) <= 105 and shares["SUMO step"] > 20, shares  # parts of one wall
    stdout = _run(
        "-m",
        "experiments.env_profile",
        *(
            "--nets",
            "grid2x2",
            "--horizon",
            "60",
            "--episodes",
            "2",
            "--lights",
            "random",
            "--timing",
            "fixed_step",
        ),
    )
    assert "| signal states | " in stdout and "(4 agents)" in stdout


def _osm_cross(path: Path) -> None:
    """An OSM extract of two crossing two-way roads, 400 m each, signalled where they cross."""
    nodes = {1: (52.0, 10.0), 2: (52.0, 10.006), 3: (51.998, 10.003), 4: (52.002, 10.003), 5: (52.0, 10.003)}
    xml = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6">']
    for node, (lat, lon) in nodes.items():
        tag = '<tag k="highway" v="traffic_signals"/>' if node == 5 else ""
        xml.append(f'<node id="{node}" lat="{lat}" lon="{lon}" version="1">{tag}</node>')
    for way, refs in ((10, (1, 5, 2)), (11, (3, 5, 4))):
        members = "".join(f'<nd ref="{r}"/>' for r in refs)
        xml.append(f'<way id="{way}" version="1">{members}<tag k="highway" v="primary"/></way>')
    path.write_text("\n".join([*xml, "</osm>"]))


def test_osm_scenario_builds_a_config_the_env_runs(tmp_path):
    import marl_tsc

    osm = tmp_path / "cross.osm.xml"
    _osm_cross(osm)
    argv = ("--osm", str(osm), "--out", str(tmp_path / "out"), "--name", "cross", "--end", "120")
    argv += ("--period", "4", "--min-distance", "100")
    stdout = _run("-m", "experiments.osm_scenario", *argv)
    assert "1 signals" in stdout, stdout
    env = marl_tsc.parallel_env(net=tmp_path / "out" / "cross.sumocfg", horizon=120)
    env.reset(seed=0)
    while env.agents:
        _, _, _, _, infos = env.step({a: 0 for a in env.agents})
    assert len(env.possible_agents) == 1 and next(iter(infos.values()))["metrics"]["departed"] > 0
    assert not (ROOT / "routes.rou.xml").exists()  # randomTrips wrote into --out only
    missing = subprocess.run(
        [sys.executable, "-m", "experiments.osm_scenario", "--osm", str(tmp_path / "nope.osm"), "--out", "x"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert missing.returncode != 0 and "nope.osm: no such file" in missing.stderr


def test_the_held_out_list_refuses_a_checkout_without_its_files(tmp_path):
    from experiments.heldout import HELD_OUT

    assert len(HELD_OUT) >= 3 and all(c.end - c.begin >= 3600 for c in HELD_OUT)  # an hour each
    out = subprocess.run(
        [sys.executable, "-m", "experiments.heldout", "--scenarios", str(tmp_path), "--out", f"{tmp_path}/o"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode != 0 and "bologna/acosta/acosta_buslanes.net.xml is missing" in out.stderr
    assert not list((tmp_path / "o").glob("*.sumocfg"))  # nothing half-written
