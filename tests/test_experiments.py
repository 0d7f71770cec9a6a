"""The experiment scripts run end to end in tiny configurations (they are benchmarks, not tests:
only that they run and write their tables is checked here)."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from marl_tsc.learner import load_checkpoint
from tests.conftest import ABLATION_CITIES, ROOT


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


TINY_ENV = "[env]\ndelta = 10\nyellow = 3\ntiming = 'fixed_step'\ntime_to_teleport = -1\nphases = 'auto'\n"


def _tiny_benchmark(folder: Path, config: Path, name: str, settings: str) -> tuple[Path, Path]:
    """A benchmark of 1 training seed and max-pressure on ``config``, under a preset written to
    ``folder/name``: 10-s fixed steps plus ``settings`` (TOML; more [env] keys come first).
    Returns the preset and the benchmark's folder."""
    preset, bench = folder / name, folder / "bench"
    preset.write_text(TINY_ENV + settings)
    _run(
        "-m", "marl_tsc.benchmark", "--net", str(config), "--preset", str(preset), "--seeds", "0",
        "--runs", "1", "--baselines", "max_pressure", "--no-tune", "--out", str(bench), "--no-progress",
    )  # fmt: skip
    return preset, bench


def test_speed_benchmark_runs_tiny(tmp_path):
    stdout = _run(
        "experiments/speed.py",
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
        "experiments/ablation.py",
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
        "experiments/speed.py",
        *("--nets", "grid2x2", "--horizon", "60", "--repeats", "1", "--delta", "5", "--sumo-rl"),
        *("--out", str(tmp_path)),
    )
    assert "| grid2x2 | 4 |" in stdout and "sumo-rl sim-s/s" in stdout


def test_training_speed_runs_tiny(tmp_path):
    stdout = _run(
        "experiments/training_speed.py",
        *("--net", "single", "--episodes", "1", "--horizon", "60", "--actors", "0", "1", "--overlap"),
        *("--out", str(tmp_path)),
    )
    assert "| 0 | no | 1 |" in stdout and "| 1 | no | 1 |" in stdout and "| 1 | yes | 1 |" in stdout
    with (tmp_path / "training_speed.csv").open() as handle:
        shares = [float(row["sumo_fraction"]) for row in csv.DictReader(handle)]
    assert len(shares) == 3 and all(0 < share < 1 for share in shares), shares  # measured in actors too


def test_checkpoint_speed_runs_tiny():
    stdout = _run("experiments/checkpoint_speed.py", "--obs-dim", "5", "--agents", "2", "--buffer", "64")
    rows = [line for line in stdout.splitlines() if line.startswith(("| tensors |", "| numpy |"))]
    assert len(rows) == 2, stdout  # both formats written, read back and found to hold the same memory


def test_seed_sweep_and_preset_comparison_run_tiny(tmp_path):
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
            "2",
            "--no-progress",
        )
        assert (tmp_path / preset / "over_seeds.csv").exists()
    stdout = _run(
        "experiments/compare_presets.py", str(tmp_path / "paper"), str(tmp_path / "robust"),
        "--out", str(tmp_path / "presets.md"),
    )  # fmt: skip
    assert (
        "| single__P1 | DQN, preset paper | 2 |" in stdout
        and "| single__P1 | DQN, preset robust | 2 |" in stdout
    )
    assert "paper's DQN (Table IV) | - | 0.72 | 9.35" in stdout
    from marl_tsc import replicate

    out = tmp_path / "replication"
    compare = ["--compare", str(tmp_path / "paper"), str(tmp_path / "robust")]
    args = ["--quick", "--seeds", "0", "--out", str(out), "--no-progress", "--workers", "2", *compare]
    assert replicate.main(args) == 0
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


def test_baseline_tuning_and_the_tuned_comparison_run_tiny(tmp_path):
    from marl_tsc import replicate

    assert replicate.main(["--quick", "--seeds", "0", "--out", str(tmp_path / "rep"), "--no-progress"]) == 0
    stdout = _run(
        "experiments/tune_baselines.py", "--out", str(tmp_path / "tune"), "--runs", "1", "--patterns", "P1",
        "--only", "max_pressure", "lqf",
    )  # fmt: skip
    assert "| P1 | max_pressure |" in stdout and (tmp_path / "tune" / "tuned.json").exists()
    stdout = _run(
        "experiments/tuned_comparison.py", "--replication", str(tmp_path / "rep"), "--tuned",
        str(tmp_path / "tune" / "tuned.json"), "--runs", "1", "--out", str(tmp_path / "cmp"),
    )  # fmt: skip
    assert "| P1 | max_pressure_tuned | waiting_time | " in stdout


def test_deadlock_remedies_run_tiny(tmp_path):
    config = _tiny_config(tmp_path)
    bench = tmp_path / "bench"
    _run(
        "-m", "marl_tsc.benchmark", "--net", str(config), "--seeds", "0", "--episodes", "1", "--runs", "1",
        "--baselines", "max_pressure", "--tuning-runs", "1", "--out", str(bench), "--no-progress",
    )  # fmt: skip
    stdout = _run(
        "experiments/deadlock_remedies.py", "--net", str(config), "--benchmark", str(bench / "tiny"),
        "--seconds", "10", "60", "--max-green", "0", "30", "--runs", "1", "--workers", "1", "--out",
        str(tmp_path / "jb"),
    )  # fmt: skip
    assert (
        "| 10 | dqn_s0 |" in stdout
        and "| 60 | dqn_s0_max30 |" in stdout
        and "| 60 | max_pressure |" in stdout
        and "| 60 | lqf |" in stdout
    )


def test_fixed_offsets_run_tiny(tmp_path):
    config = _tiny_config(tmp_path)
    stdout = _run(
        "experiments/fixed_offsets.py", "--net", str(config), "--shift", "C", "--offsets", "0", "20",
        "--runs", "1", "--workers", "1",
    )  # fmt: skip
    rows = [line.split(" | ") for line in stdout.splitlines()[1:]]
    assert [row[0] for row in rows] == ["0", "20"] and all(row[2] == "0 of 1" for row in rows)


COLOGNE3 = ROOT.parent / "shared" / "scenarios" / "cologne3" / "cologne3.sumocfg"


@pytest.mark.skipif(not COLOGNE3.is_file(), reason="../shared/scenarios is absent")
def test_junction_deadlock_census_names_the_ring_and_the_order_of_watched_vehicles():
    """Tuned lqf on evaluation seed 100005: the ring of docs/cities.md ("Junction deadlocks"),
    with 82062_389_0 back on -241660955#16 before 172377_426_0."""
    stdout = _run(
        "experiments/junction_deadlock.py", "--net", str(COLOGNE3), "--preset", str(ABLATION_CITIES / "resco_unblock_id.toml"),
        "--controller", "lqf", "--options", '{"upstream": true}', "--seed", "100005", "--census",
        "--every", "60", "--watch", "82062_389_0=-241660955#16", "--watch", "172377_426_0=-241660955#16",
    )  # fmt: skip
    assert "1 of 1 runs with a ring" in stdout and "'82062_389_0': 1" in stdout
    assert "82062_389_0 before 172377_426_0: 1 runs, with a ring" in stdout


@pytest.mark.skipif(not COLOGNE3.is_file(), reason="../shared/scenarios is absent")
def test_junction_deadlock_lists_the_ring_the_env_broke():
    """Under ``resco_city_release`` the same ring is broken by one move (tests/test_deadlock.py):
    147505_416_0 onto lane 0 of -241660955#12, which leads on to -241660955#10 of its route."""
    stdout = _run(
        "experiments/junction_deadlock.py", "--net", str(COLOGNE3), "--preset", str(ABLATION_CITIES / "resco_city_release.toml"),
        "--controller", "lqf", "--options", '{"upstream": true}', "--seed", "100005", "--census",
    )  # fmt: skip
    assert "1 rings broken, 1 onto a lane leading on along the route" in stdout
    # the env broke it at 27180 s, before this script's check at 27300 s: the run still counts
    assert "1 of 1 runs with a ring (1 broken by the env before a check here saw them)" in stdout
    assert "147505_416_0 moved from" in stdout and "to -241660955#12_0 (leads on)" in stdout


def test_model_selection_runs_tiny(tmp_path):
    config = _tiny_config(tmp_path)
    preset, bench = _tiny_benchmark(
        tmp_path,
        config,
        "keep.toml",
        "[dqn]\nbatch_size = 16\n"
        "[train]\nepisodes = 2\nvalidate_every = 1\nvalidation_runs = 1\nvalidation_metric = 'delay'\n"
        "keep_validated = true\nensemble = 2\n",
    )
    assert sorted(p.name for p in (bench / "tiny" / "models" / "s0").glob("model.ep*.pt")) == [
        "model.ep0001.pt",
        "model.ep0002.pt",
    ]
    stdout = _run(
        "experiments/selection.py", "--benchmark", str(bench / "tiny"), "--net", str(config), "--preset",
        str(preset), "--runs", "2", "--validation-runs", "3", "--baseline", "max_pressure", "--workers", "1",
        "--out", str(tmp_path / "selection"),
    )  # fmt: skip
    assert "| s0_ep001 |" in stdout and "| s0_ep002 |" in stdout
    assert (
        "| mean of 3 (the benchmark's) | ep00" in stdout
        and (tmp_path / "selection" / "selection.md").exists()
    )
    stdout = _run(
        "experiments/ensembles.py", "--benchmark", str(bench / "tiny"), "--net", str(config), "--preset",
        str(preset), "--sizes", "2", "--runs", "2", "--validation-runs", "3", "--baseline", "max_pressure",
        "--workers", "1", "--out", str(tmp_path / "ensembles"),
    )  # fmt: skip
    assert "| s0_last2 | 1, 2 |" in stdout and (tmp_path / "ensembles" / "ensembles.md").exists()
    ensemble = load_checkpoint(tmp_path / "ensembles" / "ensembles" / "s0_last2.pt")
    assert len(ensemble["ensemble"]) == 2 and "buffer" not in ensemble
    models = bench / "tiny" / "models" / "s0"
    stdout = _run(
        "experiments/ensemble_agreement.py", "--net", str(config), "--preset", str(preset),
        "--checkpoints", str(models / "model.ep0001.pt"), str(models / "model.ep0002.pt"), "--seed", "5",
    )  # fmt: skip
    assert "| model.ep0001.pt |" in stdout and "| model.ep0002.pt |" in stdout
    assert "two members take the same action in" in stdout
    # the same models read back from the training's snapshots (a run without keep_validated)
    stdout = _run(
        "experiments/selection.py", "--benchmark", str(bench / "tiny"), "--from-snapshots", "--net",
        str(config), "--preset", str(preset), "--runs", "1", "--validation-runs", "3", "--baseline",
        "max_pressure", "--workers", "1", "--out", str(tmp_path / "from_snapshots"),
    )  # fmt: skip
    assert "| s0_ep001 |" in stdout and "| s0_ep002 |" in stdout
    for episode in (1, 2):
        kept = load_checkpoint(models / f"model.ep{episode:04d}.pt")
        rebuilt = load_checkpoint(tmp_path / "from_snapshots" / "kept" / models.relative_to(bench / "tiny")
                                  / f"model.ep{episode:04d}.pt")  # fmt: skip
        assert all(torch.equal(kept["q"][k], rebuilt["q"][k]) for k in kept["q"])
        assert rebuilt["counters"]["episode"] == episode and "buffer" not in rebuilt


def test_without_vehicles_runs_tiny(tmp_path):
    single = ROOT / "networks" / "single"
    routes = tmp_path / "few.rou.xml"
    routes.write_text(
        '<routes><vType id="car"/>'
        + "".join(
            f'<vehicle id="v{i}" type="car" depart="{5 * i}"><route edges="E-C C-W"/></vehicle>'
            for i in range(6)
        )
        + "</routes>"
    )
    config = tmp_path / "few.sumocfg"
    config.write_text(
        "<configuration><input>"
        f'<net-file value="{single / "single.net.xml"}"/><route-files value="{routes}"/>'
        '</input><time><begin value="0"/><end value="60"/></time></configuration>'
    )
    bench = tmp_path / "bench"
    _run(
        "-m", "marl_tsc.benchmark", "--net", str(config), "--seeds", "0", "--episodes", "1", "--runs", "1",
        "--baselines", "max_pressure", "--no-tune", "--out", str(bench), "--no-progress",
    )  # fmt: skip
    out = tmp_path / "without"
    stdout = _run(
        "experiments/without_vehicles.py", "--net", str(config), "--drop", "v1", "v4", "--benchmark",
        str(bench / "few"), "--preset", "resco", "--baseline", "max_pressure", "--runs", "1",
        "--workers", "1", "--out", str(out),
    )  # fmt: skip
    assert "| dqn_s0 |" in stdout and "| max_pressure |" in stdout
    kept = (out / "few.rou.xml").read_text()
    assert 'id="v1"' not in kept and 'id="v4"' not in kept and kept.count("<vehicle ") == 4
    missing = subprocess.run(
        [sys.executable, "experiments/without_vehicles.py", "--net", str(config), "--drop", "v9",
         "--benchmark", str(bench / "few"), "--preset", "resco", "--out", str(tmp_path / "bad")],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert missing.returncode != 0 and "--drop: ['v9'] not in the route files" in missing.stderr
    assert not (tmp_path / "bad").exists(), "nothing written"
    as_is = _run(
        "experiments/without_vehicles.py", "--net", str(config), "--benchmark", str(bench / "few"),
        "--preset", "resco", "--baseline", "max_pressure", "--runs", "1", "--workers", "1",
        "--out", str(tmp_path / "as_is"),
    )  # fmt: skip
    assert "few.sumocfg as it is, preset resco" in as_is and "| dqn_s0 |" in as_is
    assert not (tmp_path / "as_is" / "few.rou.xml").exists(), "the scenario's own routes, no copy"


def test_entry_backlog_runs_tiny(tmp_path):
    """The paper intersection for 60 s under its fixed program: nobody waits at a decision step
    (vehicles inserted a second or two late still add departure delay between them)."""
    config = _tiny_config(tmp_path)
    stdout = _run("experiments/entry_backlog.py", "--net", str(config), "--controller", "fixed")
    assert "no vehicle waited to be inserted" in stdout
    delay, time_loss, departure = (
        float(stdout.split(word)[1].split()[0]) for word in ("delay ", "loss ", "+ departure delay ")
    )
    assert delay == pytest.approx(time_loss + departure, abs=0.11) and time_loss > 0
    command = [sys.executable, "experiments/entry_backlog.py", "--net", str(config)]
    refused = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert refused.returncode == 2 and "--controller dqn needs --checkpoint" in refused.stderr


def test_q_trace_reads_the_minutes_in_green_before_the_junction_one_hot(tmp_path):
    """With option junction_id the observation ends with the agent's one-hot (1.0 on the paper
    intersection's one agent), not with the minutes in green: the minutes column must not read it."""
    config = _tiny_config(tmp_path)
    preset, bench = _tiny_benchmark(
        tmp_path,
        config,
        "junction_id.toml",
        "observation = 'queue_moving_phase'\njunction_id = true\n"
        "[dqn]\nbatch_size = 16\n[train]\nepisodes = 1\n",
    )
    model = bench / "tiny" / "models" / "s0" / "model.pt"
    stdout = _run(
        "experiments/q_trace.py", "--net", str(config), "--checkpoint", str(model),
        "--preset", str(preset), "--seed", "5", "--light", "C", "--every", "10",
    )  # fmt: skip
    rows = [line.split("|") for line in stdout.splitlines() if line.startswith("| ") and line[2].isdigit()]
    minutes = [float(cells[4]) for cells in rows]
    assert len(minutes) >= 4 and minutes[0] == 0.0 and max(minutes) < 1.0, minutes
