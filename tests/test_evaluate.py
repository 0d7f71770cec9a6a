"""The evaluation harness end to end on the real paper intersection (tiny budgets)."""

from __future__ import annotations

import csv

import networkx as nx
import pytest

from generators.netconvert import build_network
from marl_tsc import evaluate as evaluate_cli
from marl_tsc import evaluation as ev
from marl_tsc.controllers import ControllerError
from marl_tsc.files import write_csv
from marl_tsc.metrics import without_profile
from marl_tsc.signal import PhaseLayoutError

TINY = {"horizon": 120}


def _rows(path):
    with path.open() as handle:
        return list(csv.DictReader(handle))


def test_evaluation_writes_every_artefact_in_parallel(tmp_path):
    result = ev.evaluate(
        "single",
        ["P1", "P4"],
        ["fixed", "max_pressure"],
        runs=2,
        out=tmp_path,
        workers=2,
        reference="fixed",
        env_options=TINY,
        progress=False,
    )
    assert len(result.rows) == 8 and not result.failures
    for name in (
        "episodes.csv",
        "summary.csv",
        "paired.csv",
        "report.md",
        "box_avg_queue.png",
        "box_avg_wait.png",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = _rows(tmp_path / "episodes.csv")
    # run r of every controller used the same seed
    assert {(r["controller"], r["demand"], r["seed"]) for r in rows} == {
        (c, d, str(ev.EVALUATION_SEED + k))
        for c in ("fixed", "max_pressure")
        for d in ("P1", "P4")
        for k in (0, 1)
    }
    report = (tmp_path / "report.md").read_text()
    assert "Paired against fixed" in report and "max_pressure" in report


def test_parallel_and_serial_runs_agree(tmp_path):
    a, b = (
        ev.evaluate("single", ["P2"], ["lqf"], runs=2, out=tmp_path / str(workers), workers=workers,
                    env_options=TINY, progress=False, reference=None)
        for workers in (2, 1)
    )  # fmt: skip
    key = lambda r: r["seed"]  # noqa: E731
    assert [without_profile(r) for r in sorted(a.rows, key=key)] == [
        without_profile(r) for r in sorted(b.rows, key=key)
    ]


def test_interrupted_evaluation_resumes_without_recomputing(tmp_path):
    def again():
        return ev.evaluate(
            "single",
            ["P1"],
            ["random", "lqf"],
            runs=3,
            out=tmp_path,
            workers=1,
            env_options=TINY,
            progress=False,
            reference=None,
        )

    first = again()
    assert first.ran == 6
    episodes = tmp_path / "episodes.csv"
    lines = episodes.read_text().splitlines(keepends=True)
    kept = lines[:4]  # header + 3 finished rows
    episodes.write_text("".join(kept) + lines[4][: len(lines[4]) // 2])  # a row cut mid-write
    before = _rows(episodes)[:3]
    second = again()
    assert second.ran == 3
    after = _rows(episodes)
    assert len(after) == 6
    assert after[:3] == before  # finished rows untouched
    assert len({(r["controller"], r["seed"]) for r in after}) == 6  # each episode exactly once


def test_a_row_cut_in_its_last_field_is_dropped_and_counted(tmp_path, capsys):
    """A row whose last field was cut (no newline) still parses; it must not be kept."""

    def again():
        return ev.evaluate("single", ["P1"], ["lqf"], runs=3, out=tmp_path, workers=1, env_options=TINY,
                           progress=False, reference=None)  # fmt: skip

    again()
    episodes = tmp_path / "episodes.csv"
    text = episodes.read_text()
    assert text.endswith("\n")
    episodes.write_text(text[:-3])  # the last field loses its last two digits and the newline
    capsys.readouterr()
    second = again()
    assert second.ran == 1 and "dropped 1 partly written row" in capsys.readouterr().err
    lines = episodes.read_text().splitlines()
    assert len(lines) == 4 and episodes.read_text().endswith("\n")  # header + 3 whole rows
    assert len(_rows(episodes)) == 3 and len(second.rows) == 3


def test_rows_of_an_older_version_without_a_metric_run_again(tmp_path, capsys):
    """A file written before a metric existed: its rows are rerun and the header rewritten, so
    every row has every column (appending new rows under the old header would misalign them)."""

    def again():
        return ev.evaluate("single", ["P1"], ["lqf"], runs=2, out=tmp_path, workers=1, env_options=TINY,
                           progress=False, reference=None)  # fmt: skip

    first = again()
    episodes = tmp_path / "episodes.csv"
    old = [{k: v for k, v in row.items() if k != "deadlocked"} for row in _rows(episodes)]
    write_csv(episodes, old)
    capsys.readouterr()
    second = again()
    assert second.ran == 2 and "without the column(s) ['deadlocked']" in capsys.readouterr().err
    rows = _rows(episodes)
    assert len(rows) == 2 and all(r["deadlocked"] == "0.0" for r in rows)
    assert sorted(float(r["delay"]) for r in rows) == sorted(r["delay"] for r in first.rows)


def test_resume_with_another_configuration_is_refused(tmp_path):
    ev.evaluate(
        "single",
        ["P1"],
        ["lqf"],
        runs=1,
        out=tmp_path,
        workers=1,
        env_options=TINY,
        progress=False,
        reference=None,
    )
    with pytest.raises(ValueError, match="another configuration"):
        ev.evaluate(
            "single",
            ["P1"],
            ["lqf"],
            runs=1,
            out=tmp_path,
            workers=1,
            env_options={"horizon": 60},
            progress=False,
            reference=None,
        )


def test_an_evaluation_that_adds_a_controller_goes_on_in_its_folder(tmp_path):
    """One more controller (a benchmark's extra training seed) runs alone beside the rows kept;
    other options for a controller that has rows are refused, naming it."""

    def again(controllers, options):
        return ev.evaluate("single", ["P1"], controllers, runs=1, out=tmp_path, workers=1, env_options=TINY,
                           progress=False, reference=None, controller_options=options)  # fmt: skip

    again(["max_wave"], {"max_wave": {"range_m": 50.0}})
    added = again(
        ["max_wave", "max_pressure"], {"max_wave": {"range_m": 50.0}, "max_pressure": {"weighting": "lane"}}
    )
    assert added.ran == 1 and {r["controller"] for r in added.rows} == {"max_wave", "max_pressure"}
    with pytest.raises(ValueError, match=r"options of max_pressure differ"):
        again(["max_pressure"], {"max_pressure": {"weighting": "link"}})
    assert again(["max_wave"], {"max_wave": {"range_m": 50.0}}).ran == 0  # one left out: no conflict
    # options given for a controller that does not run now must not replace those its rows hold
    again(["max_wave"], {"max_wave": {"range_m": 50.0}, "max_pressure": {"weighting": "link"}})
    with pytest.raises(ValueError, match=r"options of max_pressure differ"):
        again(["max_pressure"], {"max_pressure": {"weighting": "link"}})


def test_unknown_names_list_the_valid_ones(tmp_path):
    with pytest.raises(ControllerError, match=r"\['sotl'\].*'delay_based'"):
        ev.plan("single", ["P1"], ["sotl"], runs=1)
    with pytest.raises(ValueError, match=r"unknown demand 'P7'.*'P4'"):
        ev.plan("single", ["P7"], ["fixed"], runs=1)


def test_a_t_junction_runs_on_its_program_phases_and_refuses_the_paper_phases(tmp_path):
    graph = nx.Graph()
    graph.add_node("C", x=0.0, y=0.0, kind="traffic_light")
    for name, (x, y) in {"W": (-150, 0), "E": (150, 0), "S": (0, -150)}.items():
        graph.add_node(name, x=float(x), y=float(y), kind="fringe")
        graph.add_edge("C", name, lanes=3, speed=13.42, length=150.0)
    net = build_network(graph, tmp_path, "tee")
    routes = tmp_path / "tee.rou.xml"
    routes.write_text(
        '<routes><flow id="f" begin="0" end="10" probability="0.1"><route edges="W-C C-E"/></flow></routes>'
    )
    (task,) = ev.plan(str(net), [str(routes)], ["max_pressure"], runs=1)
    assert ev.episode_task(task)["throughput"] >= 0
    with pytest.raises(PhaseLayoutError, match=r"junction 'C'.*\('N', 'through'\).*phases='program'"):
        ev.plan(str(net), [str(routes)], ["max_pressure"], runs=1, env_options={"phases": "paper"})


def test_cli_prints_a_table(tmp_path, capsys):
    code = evaluate_cli.main(
        [
            "--demand",
            "P3",
            "--controllers",
            "delay_based",
            "fixed",
            "--runs",
            "1",
            "--horizon",
            "100",
            "--out",
            str(tmp_path),
            "--workers",
            "1",
            "--no-progress",
            "--set",
            "delay_based.max_green=40",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "| delay_based |" in out and "| fixed |" in out


def test_cli_bad_controller_option(tmp_path, capsys):
    assert evaluate_cli.main(["--runs", "1", "--out", str(tmp_path), "--set", "fixed.bogus=1"]) == 2
    assert "no option(s) ['bogus']" in capsys.readouterr().err
