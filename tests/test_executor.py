"""Executors (local pool, Ray) and sweeps: retries, clear errors, resume, identical results."""

from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from marl_tsc.executor import (
    PARENT_POLL_S,
    ExecutorError,
    LocalPool,
    check_reachable,
    make_executor,
)
from marl_tsc.metrics import without_profile
from marl_tsc.sweep import load_sweep, run_sweep


def flaky(task: tuple[str, int]) -> int:
    """Fails the first ``fails`` times it is called for a task (counted in a file), then squares."""
    counter, fails = Path(task[0]), task[1]
    calls = int(counter.read_text()) if counter.exists() else 0
    counter.write_text(str(calls + 1))
    if calls < fails:
        raise RuntimeError(f"failure {calls + 1}")
    return fails * fails


def dies(task: tuple[str, int]) -> int:
    """Kills its own worker process the first ``deaths`` times it runs (counted in a file)."""
    import os
    import signal

    counter, deaths = Path(task[0]), task[1]
    calls = int(counter.read_text()) if counter.exists() else 0
    counter.write_text(str(calls + 1))
    if calls < deaths:
        os.kill(os.getpid(), signal.SIGKILL)
    return deaths


def test_a_task_whose_worker_dies_is_retried_on_a_fresh_pool_then_reported(tmp_path):
    tasks = [(str(tmp_path / "once"), 1), (str(tmp_path / "always"), 9), (str(tmp_path / "never"), 0)]
    outcomes = {Path(o.task[0]).name: o for o in LocalPool(2, retries=1).run(dies, tasks)}
    assert sorted(outcomes) == ["always", "never", "once"]  # nothing dropped, nothing raised
    # runs started depend on which deaths hit it in flight: at least its own and the retry
    assert outcomes["once"].result == 1 and outcomes["once"].attempts >= 2
    assert outcomes["never"].result == 0
    assert outcomes["always"].error is not None and "terminated abruptly" in outcomes["always"].error
    assert outcomes["always"].attempts >= 2  # its own deaths spend its one retry, then it is reported


def ticks(task: str) -> str:
    """A long task that shows it still runs: appends its pid to the file ``task`` every 0.1 s
    for 120 s."""
    for _ in range(1200):
        with open(task, "a") as handle:
            handle.write(f"{os.getpid()}\n")
        time.sleep(0.1)
    return task


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")  # an orphan nobody reaped yet is a zombie: ended
    return not (stat.is_file() and stat.read_text().rpartition(")")[2].split()[0] == "Z")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGKILL])
def test_local_workers_end_when_their_parent_is_killed(tmp_path, stop):
    """``kill`` (or ``kill -9``) of a sweep's process cannot stop its pool; its workers must not
    go on alone (a restarted run would train the same models beside them)."""
    files = [tmp_path / "a", tmp_path / "b"]
    script = (
        f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from test_executor import ticks\n"
        "from marl_tsc.executor import LocalPool\n"
        f"for outcome in LocalPool(2).run(ticks, {[str(f) for f in files]!r}): print(outcome)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 120
        while not all(f.is_file() for f in files):
            assert time.monotonic() < deadline, "the workers never started their tasks"
            assert parent.poll() is None, "the parent ended before its tasks started"
            time.sleep(0.2)
        parent.send_signal(stop)
        parent.wait(timeout=30)
        time.sleep(PARENT_POLL_S + 2.0)
        workers = {int(line) for f in files for line in f.read_text().split()}
        sizes = [f.stat().st_size for f in files]
        time.sleep(1.0)
        assert [f.stat().st_size for f in files] == sizes, "a worker still runs its task"
        assert not any(_running(pid) for pid in workers)
    finally:
        parent.kill()
        for pid in {int(line) for f in files if f.is_file() for line in f.read_text().split()}:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("workers", [1, 2])
def test_local_pool_retries_then_reports_failures(tmp_path, workers):
    tasks = [(str(tmp_path / "a"), 0), (str(tmp_path / "b"), 1), (str(tmp_path / "c"), 5)]
    outcomes = {Path(o.task[0]).name: o for o in LocalPool(workers, retries=1).run(flaky, tasks)}
    assert sorted(outcomes) == ["a", "b", "c"]  # nothing dropped
    assert (outcomes["a"].result, outcomes["a"].attempts) == (0, 1)
    assert (outcomes["b"].result, outcomes["b"].attempts) == (1, 2)
    # the message, and where it was raised (the worker's frame, also across processes)
    assert re.fullmatch(
        r"RuntimeError: failure 2 \(raised at test_executor\.py:\d+ in flaky\)", outcomes["c"].error
    )
    assert outcomes["c"].attempts == 2


def test_unknown_backend_and_misplaced_address():
    with pytest.raises(ExecutorError, match=r"unknown backend 'dask'; expected one of \['local', 'ray'\]"):
        make_executor("dask")
    with pytest.raises(ExecutorError, match=r"--address needs --backend ray"):
        make_executor("local", address="auto")


def test_missing_ray_gives_an_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ExecutorError, match=r"pip install 'marl_tsc\[ray\]'"):
        make_executor("ray")


def test_unreachable_or_malformed_ray_address_fails_within_seconds():
    start = time.perf_counter()
    with pytest.raises(ExecutorError, match=r"cannot reach a Ray cluster at 127\.0\.0\.1:9 within 5 s"):
        check_reachable("127.0.0.1:9")  # what make_executor("ray", address=...) runs first
    assert time.perf_counter() - start < 10
    with pytest.raises(ExecutorError, match=r"Ray address 'head' is not 'auto' or host:port"):
        check_reachable("head")


SWEEP = """
nets = ["single"]
demands = ["P1"]
controllers = ["max_pressure", "fixed"{extra}]
train_seeds = [0]
episodes = 1
runs = 3
[env]
horizon = 120
"""


def _sweep(tmp_path: Path, extra: str = "") -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.format(extra=extra))
    return path


def _rows(path: Path) -> list[tuple]:
    with path.open() as handle:
        return sorted(tuple(without_profile(r).values()) for r in csv.DictReader(handle))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('nets = ["single"]\nrunz = 3', r"unknown key\(s\) \['runz'\]"),
        ("runs = 3", r"'nets' is required"),
        ('nets = ["single"]\ncontrollers = ["sotl"]', r"unknown controller\(s\) \['sotl'\]"),
        ('nets = ["single"]\nruns = 0', r"'runs' must be a positive int"),
        ('nets = "single"', r"'nets' must be a non-empty list of str"),
        ('nets = ["single"]\npreset = "fast"', r"unknown preset 'fast'"),
    ],
)
def test_bad_sweep_configs_are_named(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_sweep(path)


def test_sweep_resumes_after_an_interrupt_with_the_same_results(tmp_path):
    config = load_sweep(_sweep(tmp_path))
    run_sweep(config, tmp_path / "a", workers=1, progress=False)
    episodes = tmp_path / "a" / "eval" / "single__P1" / "episodes.csv"
    complete = _rows(episodes)
    assert len(complete) == 6
    lines = episodes.read_text().splitlines()
    episodes.write_text("\n".join(lines[:3]) + "\n" + lines[3][:10])  # killed mid-write
    result = run_sweep(config, tmp_path / "a", workers=1, progress=False)
    assert _rows(episodes) == complete
    assert not result["failures"]


def test_ray_pool_runs_retries_and_reports(ray_instance, tmp_path):
    tasks = [(str(tmp_path / "a"), 0), (str(tmp_path / "b"), 1), (str(tmp_path / "c"), 5)]
    outcomes = {Path(o.task[0]).name: o for o in make_executor("ray", retries=1).run(flaky, tasks)}
    assert outcomes["a"].result == 0 and outcomes["b"].result == 1
    assert "failure 2" in outcomes["c"].error


def test_a_ray_task_whose_worker_dies_is_retried_on_a_fresh_worker_then_reported(ray_instance, tmp_path):
    tasks = [(str(tmp_path / "once"), 1), (str(tmp_path / "always"), 9), (str(tmp_path / "never"), 0)]
    outcomes = {Path(o.task[0]).name: o for o in make_executor("ray", retries=1).run(dies, tasks)}
    assert outcomes["once"].result == 1 and outcomes["never"].result == 0
    assert "WorkerCrashedError" in outcomes["always"].error
    assert (tmp_path / "once").read_text() == "2" and (tmp_path / "always").read_text() == "2"  # 1 + retries


def test_sweep_on_ray_matches_the_local_pool(ray_instance, tmp_path):
    import torch

    config = load_sweep(_sweep(tmp_path, ', "dqn"'))
    run_sweep(config, tmp_path / "local", workers=2, progress=False)
    run_sweep(config, tmp_path / "ray", backend="ray", progress=False)
    local, remote = (tmp_path / b / "eval" / "single__P1" / "episodes.csv" for b in ("local", "ray"))
    assert _rows(local) == _rows(remote) and len(_rows(local)) == 9
    weights = [
        torch.load(tmp_path / b / "models" / "single__P1__s0.pt", weights_only=False)["q"]
        for b in ("local", "ray")
    ]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])


def test_over_seeds_reports_spread_worst_seed_and_gridlock():
    from marl_tsc.sweep import over_seeds

    rows = [
        {"scenario": "s", "controller": c, "metric": m, "mean": v}
        for c, q, w in (("dqn_s0", 0.5, 10.0), ("dqn_s1", 3.0, 90.0), ("max_pressure", 0.4, 9.0))
        for m, v in (("avg_queue", q), ("avg_wait", w))
    ]
    (queue, wait) = over_seeds(rows)
    assert (queue["seeds"], queue["mean"], queue["worst_seed"], queue["gridlocked"]) == (2, 1.75, "dqn_s1", 1)
    assert wait["best"] == 10.0 and wait["worst"] == 90.0
