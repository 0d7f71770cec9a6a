"""The replication command end to end in quick mode, and presets."""

from __future__ import annotations

import json

import pytest

from marl_tsc import replicate as rep
from marl_tsc.metrics import without_profile
from marl_tsc.presets import load_preset
from tests.conftest import ABLATION_CITIES

# one xdist worker runs this module, so its module-scoped fixture runs once (make test: --dist loadgroup)
pytestmark = pytest.mark.xdist_group("replicate")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    assert rep.main(["--quick", "--out", str(out), "--no-progress", "--workers", "2"]) == 0
    return out


def _episodes(path):
    import csv

    with path.open() as handle:
        return sorted(tuple(without_profile(r).values()) for r in csv.DictReader(handle))


def test_quick_replication_writes_every_artefact(quick):
    tmp_path = quick
    for name in (
        "report.md",
        "results.json",
        "table4.csv",
        "fig4_training.png",
        "fig5_avg_queue.png",
        "fig5_avg_wait.png",
        "fig5_improvement.csv",
        "rl_vs_benchmarks.csv",
        "table4_by_seed.csv",
        "models/P1_s0.pt",
        "models/P3_s1.pt",
        "training/P2_s1.csv",
        "eval/episodes.csv",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    assert any((tmp_path / "tensorboard" / "P1_s0").iterdir())
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["seeds"] == [0, 1]  # quick mode trains two seeds per pattern
    assert len(results["table4"]) == 12 and len(results["table4_by_seed"]) == 24
    report = (tmp_path / "report.md").read_text()
    # the report's numbers are the measured ones: each cell is the mean over the seeds' models
    cell = next(r for r in results["table4"] if (r["train"], r["test"]) == ("P2", "P3"))
    per_seed = [r["avg_queue"] for r in results["table4_by_seed"] if (r["train"], r["test"]) == ("P2", "P3")]
    assert cell["seeds"] == 2 and cell["avg_queue"] == pytest.approx(sum(per_seed) / 2)
    assert (cell["avg_queue_best"], cell["avg_queue_worst"]) == (min(per_seed), max(per_seed))
    assert f"{cell['avg_queue']:.2f} [{cell['avg_queue_best']:.2f}, {cell['avg_queue_worst']:.2f}]" in report
    # the seeds' models differ (independent training), and every benchmark is compared per seed
    assert per_seed[0] != per_seed[1]
    against = {(r["benchmark"], r["demand"]) for r in results["rl_vs_benchmarks"]}
    assert against == {(b, d) for b in rep.BENCHMARKS for d in rep.TEST_PATTERNS}
    assert all(r["seeds"] == 2 for r in results["rl_vs_benchmarks"])
    cells = {(r["train"], r["test"]): r for r in results["generalisation"]}
    assert set(cells) == {(t, d) for t in rep.TRAIN_PATTERNS for d in rep.TEST_PATTERNS}
    assert all(r["seeds"] == 2 and r["reference"] == "max_pressure" for r in cells.values())
    assert "## Generalisation against max-pressure, over training seeds" in report
    assert "0.72 / 9.35" in report  # the paper's own Table IV beside ours
    assert "27-73%" in report and "42-79%" in report


def test_bad_training_seeds_are_named(tmp_path, capsys):
    assert rep.main(["--quick", "--out", str(tmp_path), "--seeds", "-1"]) == 2
    assert "--seeds [-1]: expected one or more training seeds >= 0" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_paper_preset_is_table_ii():
    preset = load_preset("paper")
    d = preset.dqn
    assert (d.optimizer, d.learning_rate, d.momentum) == ("sgd", 0.01, 0.9)
    assert (d.buffer_size, d.batch_size, d.gamma) == (10_000, 128, 0.999)
    assert (d.eps_start, d.eps_end, d.target_update_seconds) == (0.9, 0.05, 1800)
    assert preset.episodes == 200 and preset.env["delta"] == 10 and preset.env["yellow"] == 3


def test_bad_presets_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"unknown preset 'fast'.*'paper'"):
        load_preset("fast")
    bad = tmp_path / "mine.toml"
    bad.write_text("[dqn]\nlearning_rat = 0.1\n")
    with pytest.raises(ValueError, match=r"mine.toml: unknown key\(s\) \['learning_rat'\] in \[dqn\]"):
        load_preset(bad)
    bad.write_text("[dqn]\noptimizer = 'rmsprop'\n")
    with pytest.raises(ValueError, match="optimizer must be 'sgd' or 'adam'"):
        load_preset(bad)
    bad.write_text("[train]\nkeep_validated = 1\n")
    with pytest.raises(ValueError, match=r"mine.toml: \[train\] keep_validated must be true or false, got 1"):
        load_preset(bad)
    bad.write_text("[train]\nkeep_validated = true\n")
    assert (
        load_preset(bad).keep_validated
        and not load_preset(ABLATION_CITIES / "resco_unblock_id.toml").keep_validated
    )


def test_quick_replication_on_ray_equals_the_local_pool(quick, ray_instance, tmp_path):
    """Training seed 1 alone on Ray: its models and the benchmarks give the local pool's rows."""
    argv = ["--quick", "--seeds", "1", "--out", str(tmp_path), "--no-progress", "--backend", "ray"]
    assert rep.main(argv) == 0
    ray = _episodes(tmp_path / "eval" / "episodes.csv")
    local = [row for row in _episodes(quick / "eval" / "episodes.csv") if not row[0].endswith("_s0")]
    assert ray == local and any(row[0] == "dqn_P2_s1" for row in ray)
    ours, theirs = (json.loads((p / "results.json").read_text())["table4_by_seed"] for p in (tmp_path, quick))
    assert ours == [row for row in theirs if row["seed"] == 1]


def test_the_study_reports_its_time_inside_sumo(quick):
    """Every training log row and evaluation row records the wall seconds its episode spent in
    SUMO's step (more than nothing, less than the episode), and the report states the shares."""
    import csv

    results = json.loads((quick / "results.json").read_text())
    profile = results["profile"]
    for phase in ("training", "evaluation"):
        assert 0 < profile[f"{phase}_sumo_s"] < profile[f"{phase}_episode_s"], phase
    with (quick / "eval" / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert all(0 < float(r["sumo_s"]) < float(r["wall_s"]) for r in rows)
    with (quick / "training" / "P1_s0.csv").open() as handle:
        log = list(csv.DictReader(handle))
    assert all(0 < float(r["sumo_s"]) < float(r["wall_s"]) for r in log)
    share = profile["evaluation_sumo_s"] / profile["evaluation_episode_s"]
    assert f"evaluation {share:.0%}" in (quick / "report.md").read_text()


def test_training_eta_extrapolates_the_pace_so_far():
    from marl_tsc.pipeline import _training_eta

    # 3 of 15 models in 6 minutes: 12 more at 2 minutes each
    assert _training_eta(3, 15, 360.0) == "trained 3/15 models in 6.0 min; training ETA 24.0 min"
    assert _training_eta(9, 15, 6.0, 9) == "trained 9/15 models in 0.1 min (9 were already trained)"
    assert (
        _training_eta(10, 15, 366.0, 9)
        == "trained 10/15 models in 6.1 min (9 were already trained); training ETA 30.5 min"
    ), "a resumed study's finished models say nothing about the pace"
