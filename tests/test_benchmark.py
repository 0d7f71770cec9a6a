"""``python -m marl_tsc.benchmark``: the RESCO protocol end to end on a tiny .sumocfg."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
import shutil
import subprocess
import sys

import pytest

from marl_tsc import evaluation, pipeline
from marl_tsc.benchmark import BASELINES, RESCO_PUBLISHED, SUMMARY_COLUMNS, benchmark, main, plan_benchmark
from marl_tsc.files import package_data, read_toml, write_csv
from marl_tsc.presets import TRAIN_KEYS, load_preset
from marl_tsc.tuning import CITY_GRIDS, configurations, tune, without_upstream
from tests.conftest import ABLATION_CITIES, ROOT, SINGLE

# the tests that read the module-scoped benchmark_run share one xdist worker, so that it runs once
# (make test: --dist loadgroup); the others go to whichever worker is free
SHARED = pytest.mark.xdist_group("benchmark_run")


@pytest.fixture(scope="module")
def tiny_sumocfg(tmp_path_factory):
    """The paper intersection under P1 for a 120-s window, as a scenario file brings it."""
    folder = tmp_path_factory.mktemp("tiny")
    config = folder / "tiny.sumocfg"
    config.write_text(
        "<configuration><input>"
        f'<net-file value="{SINGLE / "single.net.xml"}"/><route-files value="{SINGLE / "P1.rou.xml"}"/>'
        '</input><time><begin value="0"/><end value="120"/></time></configuration>'
    )
    return config


@pytest.fixture(scope="module")
def benchmark_run(tiny_sumocfg, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "1", "--episodes", "2", "--runs", "2"]
    assert main([*argv, "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return out


def _csv(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_protocol_preset_is_resco():
    env = read_toml(package_data("presets") / "resco.toml")["env"]
    assert (env["delta"], env["yellow"], env["timing"], env["time_to_teleport"]) == (10, 3, "fixed_step", -1)
    assert "horizon" not in env, "each scenario's own window"


@SHARED
def test_summary_has_every_controller_and_training_seed(benchmark_run):
    rows = _csv(benchmark_run / "summary.csv")
    assert tuple(rows[0]) == SUMMARY_COLUMNS
    assert [(r["controller"], r["training_seed"]) for r in rows] == [
        ("dqn", "0"),
        ("dqn", "1"),
        *((b, "") for b in BASELINES),
    ]
    episodes = _csv(benchmark_run / "tiny" / "eval" / "episodes.csv")
    for row in rows:
        assert row["runs"] == "2"
        label = f"dqn_s{row['training_seed']}" if row["controller"] == "dqn" else row["controller"]
        delays = [float(e["delay"]) for e in episodes if e["controller"] == label]
        assert len(delays) == 2 and math.isclose(float(row["delay_eval"]), sum(delays) / 2)
        if row["controller"] == "dqn":  # RESCO's number: the best training episode
            log = _csv(benchmark_run / "tiny" / "models" / f"s{row['training_seed']}" / "training.csv")
            assert len(log) == 2
            assert math.isclose(float(row["delay_best_episode"]), min(float(e["delay"]) for e in log))
            assert row["model"] in {"episode 1", "episode 2"}, "the checkpoint that ran"
        else:
            assert row["delay_best_episode"] == "" and row["model"] == ""
    assert len({r["delay_eval"] for r in rows}) > 3, "controllers differ"


@SHARED
def test_baselines_are_tuned_on_validation_seeds_and_run_with_what_was_selected(benchmark_run):
    folder = benchmark_run / "tiny" / "tuning"
    tuned = json.loads((folder / "tuned.json").read_text())
    assert sorted(tuned) == sorted(BASELINES)
    search = _csv(folder / "search.csv")
    assert sorted(r["label"] for r in search) == sorted(configurations(CITY_GRIDS)), "every configuration"
    for baseline in BASELINES:
        mine = [r for r in search if r["baseline"] == baseline]
        best = min(mine, key=lambda r: float(r["delay"]))  # the learner's metric under resco
        assert tuned[baseline] == json.loads(best["options"])
    seeds = {int(r["seed"]) for r in _csv(folder / "episodes.csv")}
    assert seeds == {200000, 200001, 200002}, "the preset's 3 validation runs, never evaluation seeds"
    summary = {r["controller"]: r for r in _csv(benchmark_run / "summary.csv")}
    evaluated = json.loads((benchmark_run / "tiny" / "eval" / "config.json").read_text())
    for baseline in BASELINES:
        assert json.loads(summary[baseline]["options"]) == tuned[baseline]
        if tuned[baseline]:
            assert evaluated["controller_options"][baseline] == {"controller": baseline, **tuned[baseline]}
    assert {int(r["seed"]) for r in _csv(benchmark_run / "tiny" / "eval" / "episodes.csv")} == {
        100000,
        100001,
    }
    assert summary["dqn"]["options"] == ""
    assert "Baselines tuned on 3 validation runs" in (benchmark_run / "report.md").read_text()


def test_no_tune_runs_the_defaults(tiny_sumocfg, tmp_path):
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "--episodes", "1", "--runs", "1"]
    argv += ["--baselines", "max_pressure", "--no-tune", "--out", str(tmp_path), "--no-progress"]
    assert main([*argv, "--preset", str(ABLATION_CITIES / "resco_city.toml")]) == 0
    assert not (tmp_path / "tiny" / "tuning").exists()
    options = json.loads((tmp_path / "tiny" / "eval" / "config.json").read_text())["controller_options"]
    assert "max_pressure" not in options, "its defaults"
    report = (tmp_path / "report.md").read_text()
    assert "not tuned: `--no-tune`" in report
    assert "learner preset `resco_city` (extends `resco_unblock_id`, `resco_unblock`, `resco`)" in report


@SHARED
def test_report_and_curves(benchmark_run):
    report = (benchmark_run / "report.md").read_text()
    assert "## tiny" in report and "paired vs max_pressure" in report
    assert "protocol `resco`, learner preset `city` (extends `resco`)" in report  # the default learner
    # the report opens with the answer: one row per training seed against the best baseline
    answer = report[report.index("## The answer") : report.index("## tiny")]
    assert report.index("## The answer") < report.index("Delay: time loss")
    rows = [line for line in answer.splitlines() if line.startswith("| tiny |")]
    assert [row.split(" | ")[1] for row in rows] == ["0", "1"]
    assert all(row.rstrip(" |").rsplit("| ", 1)[1] in {"yes", "no", "tie"} for row in rows)
    assert "dqn over 2 training seeds" in report and "paired vs best baseline (" in report
    assert "dqn below the best baseline (" in report
    assert (
        "Wall time of this call: training and the baselines' tuning (one pool)" in report
        and "(resumed)" not in report
    )
    assert (benchmark_run / "tiny" / "training.png").stat().st_size > 0


def test_the_plan_trains_every_seed_and_runs_the_chosen_baselines(tiny_sumocfg, tmp_path):
    preset = load_preset("resco")
    jobs, plans, names = plan_benchmark(
        preset, [str(tiny_sumocfg)], [0, 3], tmp_path, 5, 7, False, ("max_pressure",)
    )
    assert [j.label for j in jobs] == ["tiny/dqn_s0", "tiny/dqn_s3"]
    assert [(j.config.seed, j.config.episodes, j.config.validation_metric) for j in jobs] == [
        (0, 7, "delay"),
        (3, 7, "delay"),
    ]
    assert jobs[0].config.env_options == preset.env
    (plan,) = plans
    assert plan.controllers == ("dqn_s0", "dqn_s3", "max_pressure") and plan.runs == 5
    assert plan.models == {"dqn_s0": "tiny/dqn_s0", "dqn_s3": "tiny/dqn_s3"} and names == {
        str(tiny_sumocfg): "tiny"
    }


@SHARED
def test_a_second_call_resumes_without_rework(benchmark_run, tiny_sumocfg, capsys):
    before = (benchmark_run / "summary.csv").read_text()
    model = benchmark_run / "tiny" / "models" / "s0" / "model.pt"
    stamp = model.stat().st_mtime_ns
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "1", "--episodes", "2", "--runs", "2"]
    assert main([*argv, "--out", str(benchmark_run), "--workers", "1", "--no-progress"]) == 0
    assert (benchmark_run / "summary.csv").read_text() == before
    assert model.stat().st_mtime_ns == stamp, "a finished model trains no further"
    report = (benchmark_run / "report.md").read_text()
    assert re.search(r"It found 2 of 2 models trained and (\d+) of \1 evaluation runs done before it", report)


@SHARED
def test_one_more_training_seed_goes_on_in_a_finished_folder(benchmark_run, tiny_sumocfg, tmp_path):
    """Seed 2 added to a finished two-seed benchmark: it trains and is evaluated alone; the
    models, tuning and evaluation rows already there are kept, not redone."""
    out = tmp_path / "bench"
    shutil.copytree(benchmark_run, out)
    rows_before = _csv(out / "tiny" / "eval" / "episodes.csv")
    stamp = (out / "tiny" / "models" / "s0" / "model.pt").stat().st_mtime_ns
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "1", "2", "--episodes", "2", "--runs", "2"]
    assert main([*argv, "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    rows = _csv(out / "tiny" / "eval" / "episodes.csv")
    assert rows[: len(rows_before)] == rows_before
    assert [r["controller"] for r in rows[len(rows_before) :]] == ["dqn_s2", "dqn_s2"]
    assert (out / "tiny" / "models" / "s0" / "model.pt").stat().st_mtime_ns == stamp
    seeds = {r["training_seed"] for r in _csv(out / "summary.csv") if r["controller"] == "dqn"}
    assert seeds == {"0", "1", "2"}
    assert "It found 2 of 3 models trained" in (out / "report.md").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--protocol", "sumo-rl"], "--protocol: unknown protocol 'sumo-rl'"),
        (["--seeds", "0", "0"], "--seeds: distinct training seeds"),
        (["--runs", "0"], "--runs must be an int >= 1"),
        (["--tuning-runs", "0"], "--tuning-runs must be an int >= 1"),
        (["--net", "missing.sumocfg"], "missing.sumocfg"),
        (["--baselines", "fixed"], "--baselines: the paired comparisons need max_pressure"),
        (["--baselines", "max_pressure", "sotl"], "--baselines: unknown ['sotl']"),
        (["--preset", "experiments/presets/robust.toml"], "protocol 'resco' fixes"),
    ],
)
def test_bad_arguments_are_named(argv, message, tiny_sumocfg, tmp_path, capsys):
    base = {"--net": [str(tiny_sumocfg)], "--out": [str(tmp_path / "out")]}
    for flag, *values in [argv]:
        base[flag] = values
    flat = [x for flag, values in base.items() for x in (flag, *values)]
    assert main([*flat, "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out" / "summary.csv").exists()


@SHARED
def test_the_report_sets_published_numbers_and_the_programs_calibration_beside_ours(
    benchmark_run, tiny_sumocfg, monkeypatch
):
    monkeypatch.setitem(RESCO_PUBLISHED, "tiny", {"IDQN": 1.0, "FIXED": 2.0})
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "1", "--episodes", "2", "--runs", "2"]
    assert main([*argv, "--out", str(benchmark_run), "--workers", "1", "--no-progress"]) == 0
    report = (benchmark_run / "report.md").read_text()
    assert (
        "RESCO's published delays (its repository, lowest training episode): IDQN 1.0, FIXED 2.0." in report
    )
    episodes = _csv(benchmark_run / "tiny" / "eval" / "episodes.csv")
    lowest = min(float(e["delay"]) for e in episodes if e["controller"] == "fixed")
    assert f"at their lowest of 2 evaluation runs here: {lowest:.1f} s/veh" in report
    assert "against RESCO's FIXED (its fixed-time baseline) 2.0" in report


@SHARED
def test_the_report_names_the_runs_with_deadlock_rings(benchmark_run, tiny_sumocfg):
    report = (benchmark_run / "report.md").read_text()
    assert "Deadlock rings" not in report  # the tiny intersection has none
    episodes = benchmark_run / "tiny" / "eval" / "episodes.csv"
    rows = _csv(episodes)
    first = next(r for r in rows if r["controller"] == "max_pressure")
    first["deadlocked"] = "4.0"  # as a run with a ring of four vehicles records it
    write_csv(episodes, rows)
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "1", "--episodes", "2", "--runs", "2"]
    assert main([*argv, "--out", str(benchmark_run), "--workers", "1", "--no-progress"]) == 0
    report = (benchmark_run / "report.md").read_text()
    assert (
        "Deadlock rings (metric `deadlocked`: vehicles each waiting for the next) in: max_pressure 1/2."
        in report
    )
    summary = {r["controller"]: r for r in _csv(benchmark_run / "summary.csv") if r["training_seed"] == ""}
    assert summary["max_pressure"]["deadlocked_runs"] == "1" and summary["fixed"]["deadlocked_runs"] == "0"
    assert summary["max_pressure"]["released_runs"] == "0" and "stands to the end of its run" in report
    first["released"] = "1.0"  # as a run under release_rings records the ring it broke
    write_csv(episodes, rows)
    assert main([*argv, "--out", str(benchmark_run), "--workers", "1", "--no-progress"]) == 0
    report = (benchmark_run / "report.md").read_text()
    assert "Env option `release_rings` broke them (a vehicle of each ring moved on" in report
    summary = {r["controller"]: r for r in _csv(benchmark_run / "summary.csv") if r["training_seed"] == ""}
    assert summary["max_pressure"]["released_runs"] == "1" and summary["fixed"]["released_runs"] == "0"
    first["deadlocked"], first["released"] = "0.0", "0.0"
    write_csv(episodes, rows)  # the shared run as it was: its episodes, and the files made from them
    assert main([*argv, "--out", str(benchmark_run), "--workers", "1", "--no-progress"]) == 0
    assert all(r["deadlocked_runs"] == "0" for r in _csv(benchmark_run / "summary.csv"))


@SHARED
def test_compare_learners_reads_benchmark_folders(benchmark_run, tmp_path):
    script = ROOT / "experiments" / "compare_learners.py"
    out = tmp_path / "compare.md"
    done = subprocess.run(
        [sys.executable, str(script), f"base={benchmark_run}", f"again={benchmark_run}", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    rows = [
        line
        for line in out.read_text().splitlines()
        if line.startswith("| base") or line.startswith("| again")
    ]
    assert len(rows) == 2 and "| tiny | 2 |" in rows[0]
    assert "reference" in rows[0]
    assert "s0 +0.0 [+0.0, +0.0]; s1 +0.0 [+0.0, +0.0]" in rows[1]  # a folder against itself
    summary = {r["controller"]: r for r in _csv(benchmark_run / "summary.csv") if r["controller"] != "dqn"}
    best = min(summary, key=lambda name: float(summary[name]["delay_eval"]))
    assert f"/2 ({best} " in rows[0]


# What each ablation of preset resco_unblock_id changes against it (docs/ablation.md says "one
# change"; resco_unblock_id_sq and _wait change the reward with its scale, _wait the observation too).
ID_ABLATION_CHANGES = {
    "resco_unblock_id_buffer": {"dqn.buffer_size"},
    "resco_unblock_id_demand": {"env.observation"},
    "resco_unblock_id_ep200": {"episodes"},
    "resco_unblock_id_keep": {"keep_validated"},
    "resco_unblock_id_sq": {"env.reward", "dqn.reward_scale"},
    "resco_unblock_id_val10": {"validation_runs"},
    "resco_unblock_id_wait": {"env.reward", "env.observation", "dqn.reward_scale"},
}


def _preset_differences(preset, base) -> set[str]:
    env = {f"env.{k}" for k in preset.env.keys() | base.env.keys() if preset.env.get(k) != base.env.get(k)}
    dqn = {
        f"dqn.{f.name}"
        for f in dataclasses.fields(base.dqn)
        if getattr(preset.dqn, f.name) != getattr(base.dqn, f.name)
    }
    train = {name for name in TRAIN_KEYS if getattr(preset, name) != getattr(base, name)}
    return env | dqn | train


def test_each_ablation_of_the_city_preset_changes_what_it_says():
    base = load_preset(ABLATION_CITIES / "resco_unblock_id.toml")
    paths = sorted((ROOT / "experiments" / "ablation_cities").glob("resco_unblock_id_*.toml"))
    assert {p.stem for p in paths} == set(ID_ABLATION_CHANGES), "name each new ablation's change here"
    for path in paths:
        assert _preset_differences(load_preset(path), base) == ID_ABLATION_CHANGES[path.stem], path.name
    assert (
        load_preset(ROOT / "experiments" / "ablation_cities" / "resco_unblock_id_buffer.toml").dqn.buffer_size
        == 100_000
    )


def test_the_city_preset_is_the_ablation_it_was_chosen_from():
    # docs/ablation.md's numbers for resco_unblock_id_buffer are resco_city's: the same settings
    city = load_preset(ABLATION_CITIES / "resco_city.toml")
    chosen = load_preset(ROOT / "experiments" / "ablation_cities" / "resco_unblock_id_buffer.toml")
    assert _preset_differences(city, chosen) == set()
    assert _preset_differences(city, load_preset(ABLATION_CITIES / "resco_unblock_id.toml")) == {
        "dqn.buffer_size"
    }


def test_the_release_keep_preset_only_keeps_the_validated_models():
    base = load_preset(ABLATION_CITIES / "resco_city_release.toml")
    keep = load_preset(ROOT / "experiments" / "ablation_cities" / "resco_city_release_keep.toml")
    assert _preset_differences(keep, base) == {"keep_validated"}
    assert keep.keep_validated and base.env["release_rings"] is True


def test_the_release_ensemble_preset_only_adds_the_ensemble():
    base = load_preset(ABLATION_CITIES / "resco_city_release.toml")
    ens = load_preset(ROOT / "experiments" / "ablation_cities" / "resco_city_release_ens.toml")
    assert _preset_differences(ens, base) == {"ensemble"}
    assert ens.ensemble == 4 and base.ensemble == 0


@pytest.mark.parametrize(
    ("name", "change", "value"),
    [
        ("n3", "n_step", 3),
        ("dueling", "dueling", True),
        ("lr3e-4", "learning_rate", 3e-4),
        ("gamma95", "gamma", 0.95),
    ],
)
def test_the_release_learner_ablations_change_one_setting(name, change, value):
    base = load_preset(ABLATION_CITIES / "resco_city_release.toml")
    variant = load_preset(ROOT / "experiments" / "ablation_cities" / f"resco_city_release_{name}.toml")
    assert _preset_differences(variant, base) == {f"dqn.{change}"}
    assert getattr(variant.dqn, change) == value != getattr(base.dqn, change)


def test_the_falling_learning_rate_preset_changes_only_the_schedule_of_the_shorter_discount():
    folder = ROOT / "experiments" / "ablation_cities"
    base = load_preset(folder / "resco_city_release_gamma95.toml")
    variant = load_preset(folder / "resco_city_release_gamma95_lrdecay.toml")
    assert _preset_differences(variant, base) == {"dqn.lr_end"}
    assert (variant.dqn.learning_rate, variant.dqn.lr_end, base.dqn.lr_end) == (1e-3, 1e-4, None)
    assert variant.dqn.lr_decay_decisions == 100 * 3600 // variant.env["delta"]


def test_the_backlog_preset_changes_only_the_observation_and_reward_of_the_shorter_discount():
    folder = ROOT / "experiments" / "ablation_cities"
    base = load_preset(folder / "resco_city_release_gamma95.toml")
    variant = load_preset(folder / "resco_city_release_gamma95_backlog.toml")
    assert _preset_differences(variant, base) == {"env.observation", "env.reward"}
    chosen = (variant.env["observation"], variant.env["reward"])
    assert chosen == ("queue_moving_backlog_phase", "neg_queue_backlog")


def test_the_backlog_reward_preset_changes_only_the_reward_of_the_shorter_discount():
    folder = ROOT / "experiments" / "ablation_cities"
    base = load_preset(folder / "resco_city_release_gamma95.toml")
    variant = load_preset(folder / "resco_city_release_gamma95_backlog_reward.toml")
    assert _preset_differences(variant, base) == {"env.reward"}
    chosen = (variant.env["observation"], variant.env["reward"])
    assert chosen == ("queue_moving_phase", "neg_queue_backlog")


def test_the_shipped_backlog_preset_is_the_measured_ablation():
    """The shipped preset resolves to the settings the ablation file was measured with."""
    shipped = load_preset(ABLATION_CITIES / "resco_city_release_backlog.toml")
    measured = load_preset(
        ROOT / "experiments" / "ablation_cities" / "resco_city_release_gamma95_backlog_reward.toml"
    )
    assert _preset_differences(shipped, measured) == set()
    assert _preset_differences(shipped, load_preset(ABLATION_CITIES / "resco_city_release.toml")) == {
        "env.reward",
        "dqn.gamma",
    }


def test_the_backlog_recipe_with_rings_standing_differs_from_the_shipped_one_by_the_release():
    rings_stand = load_preset(ABLATION_CITIES / "resco_city_backlog.toml")
    measured = load_preset(
        ROOT / "experiments" / "ablation_cities" / "resco_city_gamma95_backlog_reward.toml"
    )
    assert _preset_differences(rings_stand, measured) == set()
    assert _preset_differences(
        rings_stand, load_preset(ABLATION_CITIES / "resco_city_release_backlog.toml")
    ) == {"env.release_rings"}
    assert _preset_differences(rings_stand, load_preset(ABLATION_CITIES / "resco_city.toml")) == {
        "env.reward",
        "dqn.gamma",
    }
    assert not rings_stand.env.get("release_rings", False)


def test_the_scenarios_with_most_agents_train_first_and_plans_keep_the_command_line_order(
    tiny_sumocfg, tmp_path
):
    jobs, plans, names = plan_benchmark(
        load_preset("resco"), [str(tiny_sumocfg), "grid2x2"], [0, 3], tmp_path, 2, 1, False, ("max_pressure",)
    )
    grid = names["grid2x2"]
    assert [j.label for j in jobs] == [f"{grid}/dqn_s0", f"{grid}/dqn_s3", "tiny/dqn_s0", "tiny/dqn_s3"]
    assert [j.config.progress_position for j in jobs] == [0, 1, 2, 3]
    assert [p.net for p in plans] == [str(tiny_sumocfg), "grid2x2"]
    assert plans[1].models == {"dqn_s0": f"{grid}/dqn_s0", "dqn_s3": f"{grid}/dqn_s3"}


@pytest.mark.parametrize(("workers", "cores", "expected"), [(None, 2, 2), (None, 8, 4), (3, 2, 3)])
def test_the_training_pool_has_one_process_per_core_unless_told(
    workers, cores, expected, tiny_sumocfg, tmp_path, monkeypatch
):
    # --workers says "default: CPU cores": four trainings on two cores start two processes, not four
    sizes = []

    class Nothing:
        def run(self, fn, tasks):
            return iter(())

    monkeypatch.setattr(pipeline, "default_workers", lambda: cores)

    def make_executor(backend, size, address):
        sizes.append(size)
        return Nothing()

    monkeypatch.setattr(pipeline, "make_executor", make_executor)
    jobs, _, _ = plan_benchmark(load_preset("resco"), [str(tiny_sumocfg)], [0, 1, 2, 3], tmp_path, 1, 1)
    pipeline.train_models(jobs, workers=workers, progress=False)
    assert sizes == [expected]


def test_the_tuning_runs_in_the_trainings_pool_after_them_and_records_what_tune_alone_does(
    tiny_sumocfg, tmp_path, monkeypatch
):
    given = {"pipeline": [], "evaluation": []}

    def spy(name, make_executor):
        def make(*args, **kwargs):
            executor = make_executor(*args, **kwargs)
            run = executor.run

            def recorded(fn, tasks):
                tasks = list(tasks)
                given[name].append(tasks)
                return run(fn, tasks)

            executor.run = recorded
            return executor

        return make

    monkeypatch.setattr(pipeline, "make_executor", spy("pipeline", pipeline.make_executor))
    monkeypatch.setattr(evaluation, "make_executor", spy("evaluation", evaluation.make_executor))
    out = tmp_path / "bench"
    chosen = ("max_pressure", "lqf")
    benchmark(
        [str(tiny_sumocfg)], [0, 1], out, episodes=1, runs=1, baselines=chosen, workers=2, progress=False
    )
    preset = load_preset("resco")
    grids = {b: CITY_GRIDS[b] for b in chosen}
    if float(preset.env.get("upstream", 0.0)) <= 0:
        grids = without_upstream(grids)
    (pool,) = given["pipeline"]  # one pool for the trainings and the tuning
    assert [kind for kind, _ in pool] == ["training"] * 2 + ["episode"] * 3 * len(configurations(grids))
    assert {task.controller for _, (_, task) in pool[2:]} == set(configurations(grids))
    (evaluation_pool,) = given["evaluation"]  # then the evaluation, in a pool of its own
    assert {task.controller for task in evaluation_pool} == {"dqn_s0", "dqn_s1", *chosen}
    alone = tune(
        str(tiny_sumocfg),
        None,
        grids,
        3,
        tmp_path / "alone",
        env_options=preset.env,
        workers=1,
        progress=False,
    )
    shared = {r["label"]: r for r in _csv(out / "tiny" / "tuning" / "search.csv")}
    assert len(shared) == len(alone.rows)
    for row in alone.rows:
        assert math.isclose(float(shared[row["label"]]["delay"]), row["delay"], rel_tol=1e-12)
    tuned = json.loads((out / "tiny" / "tuning" / "tuned.json").read_text())
    assert tuned == alone.selected
    # its report says the tuning episodes' own time: the wall from opening holds the trainings'
    own = sum(float(r["wall_s"]) for r in _csv(out / "tiny" / "tuning" / "episodes.csv"))
    assert (
        f"({own:.1f} s in its episodes, summed over workers)"
        in (out / "tiny" / "tuning" / "report.md").read_text()
    )


def test_the_benchmark_on_ray_equals_the_local_pool(ray_instance, tiny_sumocfg, tmp_path):
    argv = ["--net", str(tiny_sumocfg), "--seeds", "0", "1", "--episodes", "1", "--runs", "1"]
    argv += ["--baselines", "max_pressure", "lqf", "--workers", "2", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "local")]) == 0
    assert main([*argv, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    for path in ("summary.csv", "tiny/tuning/search.csv"):  # means summed in order of completion
        ray, local = _csv(tmp_path / "ray" / path), _csv(tmp_path / "local" / path)
        assert [list(r) for r in ray] == [list(r) for r in local] and len(ray) == len(local) > 0
        for a, b in zip(ray, local, strict=True):
            for key in a:
                assert _close(a[key], b[key]), (path, key, a[key], b[key])
    tuned = "tiny/tuning/tuned.json"
    assert (tmp_path / "ray" / tuned).read_text() == (tmp_path / "local" / tuned).read_text()


def _close(a: str, b: str) -> bool:
    try:
        x, y = float(a), float(b)
    except ValueError:
        return a == b
    return math.isclose(x, y, rel_tol=1e-12) or (math.isnan(x) and math.isnan(y))


def test_a_generated_network_is_tuned_and_evaluated_on_the_demand_it_trains_on(tiny_sumocfg, tmp_path):
    """A named network would otherwise be evaluated on all of P1-P4 (80 runs for 20) while its
    models train on P1; a .sumocfg brings its own routes."""
    jobs, plans, _ = plan_benchmark(load_preset("city"), ["grid2x2", str(tiny_sumocfg)], [0], tmp_path, 2, 1)
    assert [p.demands for p in plans] == [("P1",), None]
    assert {j.config.demand for j in jobs} == {None}  # the env's default pattern, P1, for grid2x2


def _rows_in(path) -> int:
    try:
        return max(len(path.read_text().splitlines()) - 1, 0)
    except OSError:
        return 0


@SHARED
def test_kill_9_in_training_tuning_and_evaluation_then_resume_gives_the_same_summary(
    benchmark_run, tiny_sumocfg, tmp_path
):
    """The benchmark killed with -9 once in each phase, resumed each time: its summary.csv rows
    are the uninterrupted run's (benchmark_run: the same arguments, but for two of its
    baselines only, each tuned and evaluated on its own) to the last digit."""
    import signal
    import time

    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "marl_tsc.benchmark", "--net", str(tiny_sumocfg), "--seeds", "0", "1"]
    argv += ["--episodes", "2", "--runs", "2", "--workers", "2", "--no-progress", "--out", str(out)]
    argv += ["--baselines", "max_pressure", "fixed"]
    tiny = out / "tiny"
    phases = {  # when to kill, and what shows that the phase was not done yet
        "training": (
            lambda: (tiny / "models" / "s0" / "model.pt").is_file(),
            tiny / "models" / "s1" / "training.csv",
        ),
        "tuning": (lambda: _rows_in(tiny / "tuning" / "episodes.csv") > 0, tiny / "tuning" / "tuned.json"),
        "evaluation": (lambda: _rows_in(tiny / "eval" / "episodes.csv") > 0, out / "summary.csv"),
    }
    hit = []
    for phase, (started, done) in phases.items():
        run = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while not started() and run.poll() is None:
            assert time.monotonic() < deadline, f"{phase} never started"
            time.sleep(0.02)
        run.send_signal(signal.SIGKILL)
        run.wait()
        hit.append((phase, not done.exists()))
        time.sleep(1.5)  # the orphaned workers end within a second (executor.PARENT_POLL_S)
    assert subprocess.run(argv, capture_output=True).returncode == 0
    assert hit[-1] == ("evaluation", True), hit  # the last kill came before the summary
    kept = ("dqn", "max_pressure", "fixed")
    expected = [row for row in _csv(benchmark_run / "summary.csv") if row["controller"] in kept]
    assert _csv(out / "summary.csv") == expected, hit


def test_each_map_runs_at_its_own_step_and_yellow(tmp_path, tiny_sumocfg):
    """RESCO's table gives arterial4x4 5-s steps with a 2-s yellow: its training, tuning and
    evaluation all run so; a map the table does not list (tiny) gets the preset's 10 s / 3 s."""
    from marl_tsc.protocols import RESCO_TIMING, map_timing

    assert map_timing("resco", "arterial4x4", (10, 3)) == {"delta": 5, "yellow": 2}
    assert map_timing("resco", "cologne3", (10, 3)) == {"delta": 10, "yellow": 3}
    assert map_timing("resco", "my_city", (10, 3)) == {"delta": 10, "yellow": 3}  # the default
    assert set(RESCO_TIMING) >= {"grid4x4", "arterial4x4", "cologne1", "ingolstadt21"}
    assert {"grid4x4", "arterial4x4"} <= set(RESCO_PUBLISHED)
    arterial = tmp_path / "arterial4x4.sumocfg"  # the paper intersection under RESCO's map name
    arterial.write_text(tiny_sumocfg.read_text())
    jobs, plans, _ = plan_benchmark(
        load_preset("city"), [str(arterial), str(tiny_sumocfg)], [0], tmp_path, 2, 1
    )
    by_net = {j.config.net: j.config.env_options for j in jobs}
    assert (by_net[str(arterial)]["delta"], by_net[str(arterial)]["yellow"]) == (5, 2)
    assert (by_net[str(tiny_sumocfg)]["delta"], by_net[str(tiny_sumocfg)]["yellow"]) == (10, 3)
    assert [p.env_options for p in plans] == [{"delta": 5, "yellow": 2}, {"delta": 10, "yellow": 3}]


@SHARED
def test_the_scaling_model_replays_the_benchmarks_own_task_times(benchmark_run):
    from experiments.scaling_model import main as scaling_model
    from experiments.scaling_model import makespan

    assert makespan([3.0, 2.0, 2.0, 1.0], 2) == 4.0 and makespan([3.0, 2.0], 8) == 3.0
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()) as out:
        assert scaling_model([str(benchmark_run), "--workers", "1", "2", "64"]) == 0
    text = out.getvalue()
    assert text.startswith("2 trainings (longest ")  # two training seeds of the tiny scenario
    totals = [float(line.split("|")[4]) for line in text.splitlines() if re.match(r"\| \d+ \|", line)]
    floor = float(text.split("evaluation episode): ")[1].split(" s")[0])
    assert len(totals) == 3 and totals[0] >= totals[1] >= totals[2] >= floor - 1, text
    assert "measured: Wall time of this call" in text


@pytest.mark.parametrize(
    ("name", "base", "change"),
    [
        ("out", "resco_city_release_backlog", "env.observation"),
        ("pressure", "resco_city_release_backlog", "env.reward"),
        ("gamma975", "resco_city_release_backlog", "dqn.gamma"),
        ("pressure_backlog", "resco_city_release_backlog", "env.reward"),
        ("min_green", "resco_city_release_backlog", "env.min_green"),
        ("pressure_min_green", "city_min_green", "env.reward"),
        ("min_green_ep200", "city_min_green", "episodes"),
        ("min_green_lr3e-4", "city_min_green", "dqn.learning_rate"),
        ("pressure_backlog_min_green", "city_min_green", "env.reward"),
        ("near", "city_min_green", "env.observation"),
        ("queue", "city_near", "env.reward"),
        ("pressure_near", "city_near", "env.reward"),
        ("capped_backlog", "city_near", "env.reward"),
        ("min_green10", "city_capped_backlog", "env.min_green"),
        ("switch_cost", "city_capped_backlog", "env.reward"),
    ],
)
def test_the_above_capacity_ablations_change_one_setting_of_city(name, base, change):
    """Each changes one setting of the `city` it was measured against: the one before its
    minimum green (``resco_city_release_backlog``), the one with it (``city_min_green``) or the
    one with the near counts (``city_near``) or `city` itself (``city_capped_backlog``)."""
    variant = load_preset(ABLATION_CITIES / f"city_{name}.toml")
    assert _preset_differences(variant, load_preset(ABLATION_CITIES / f"{base}.toml")) == {change}


def test_the_pressure_ablation_with_the_longer_discount_changes_only_the_discount():
    variant = load_preset(ABLATION_CITIES / "city_pressure_gamma975.toml")
    assert _preset_differences(variant, load_preset(ABLATION_CITIES / "city_pressure.toml")) == {"dqn.gamma"}
    assert variant.dqn.gamma == load_preset(ABLATION_CITIES / "city_gamma975.toml").dqn.gamma == 0.975
