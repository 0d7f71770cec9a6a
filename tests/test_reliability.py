"""Faults and bad input: a run never continues or scores the wrong model, arguments fail before
work, interrupted files recover (docs/reliability.md lists every trial)."""

from __future__ import annotations

import contextlib
import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from marl_tsc import evaluate as evaluate_cli
from marl_tsc import replicate
from marl_tsc import run as run_cli
from marl_tsc.dqn import DQNConfig
from marl_tsc.files import atomic_write
from marl_tsc.learner import previous_checkpoint
from marl_tsc.training import TrainConfig, check_identity, train
from tests.conftest import ROOT

TINY = ["--runs", "1", "--horizon", "60", "--workers", "1", "--no-progress"]


def _run(out, *args):
    return run_cli.main(["--episodes", "1", *TINY, "--out", str(out), *args])


@pytest.mark.parametrize(
    ("first", "second", "named"),
    [
        (["--net", "arterial1"], ["--net", "single"], "network: arterial1 -> single"),
        (
            ["--net", "single", "--demand", "P1"],
            ["--net", "single", "--demand", "P2"],
            "demand: 'P1' -> 'P2'",
        ),
        (["--net", "single"], ["--net", "single", "--horizon", "120"], "episode_seconds: 60 -> 120"),
    ],
)
def test_resuming_another_run_is_refused_naming_what_differs(tmp_path, capsys, first, second, named):
    assert _run(tmp_path, *first) == 0
    log = (tmp_path / "training.csv").read_text()
    capsys.readouterr()
    assert _run(tmp_path, *second, "--episodes", "2") == 2
    err = capsys.readouterr().err
    assert "holds a model of another run" in err and named in err and "choose another --out" in err
    assert (tmp_path / "training.csv").read_text() == log  # nothing mixed in


def test_a_model_of_another_network_is_evaluated_only_with_force(tmp_path, capsys):
    assert _run(tmp_path / "grid", "--net", "grid2x2") == 0
    model = f'"{tmp_path / "grid" / "model.pt"}"'
    args = ["--net", "single", "--demand", "P1", "--controllers", "dqn", "--set", f"dqn.checkpoint={model}",
            "--runs", "1", "--horizon", "60", "--workers", "1", "--no-progress"]  # fmt: skip
    capsys.readouterr()
    assert evaluate_cli.main([*args, "--out", str(tmp_path / "e1")]) == 2
    assert "was trained on grid2x2" in capsys.readouterr().err
    assert not (tmp_path / "e1" / "episodes.csv").exists()  # refused before any episode
    assert evaluate_cli.main([*args, "--out", str(tmp_path / "e2"), "--force"]) == 0
    assert "Generalisation: dqn may run on a network" in (tmp_path / "e2" / "report.md").read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--runs", "0"], "--runs must be an int >= 1, got 0"),
        (["--episodes", "0"], "--episodes must be an int >= 1, got 0"),
        (["--episodes", "-1"], "--episodes must be an int >= 1, got -1"),
    ],
)
def test_run_checks_its_counts_before_training(tmp_path, capsys, args, message):
    assert run_cli.main(["--net", "single", "--out", str(tmp_path), "--no-progress", *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "model.pt").exists()  # nothing trained


def test_replicate_refuses_zero_episodes_instead_of_the_presets(tmp_path, capsys):
    assert replicate.main(["--quick", "--out", str(tmp_path), "--episodes", "0"]) == 2
    assert "--episodes must be an int >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "models").exists()


def test_out_that_is_a_file_or_below_one_is_named(tmp_path, capsys):
    afile = tmp_path / "a.txt"
    afile.write_text("x")
    assert _run(afile, "--net", "single") == 2
    assert f"--out {afile} is a file" in capsys.readouterr().err
    assert _run(afile / "sub", "--net", "single") == 2
    assert f"lies below the file {afile}" in capsys.readouterr().err
    assert evaluate_cli.main(["--runs", "1", "--out", str(afile / "eval"), "--no-progress"]) == 2
    assert "lies below the file" in capsys.readouterr().err


def test_an_evaluation_resumes_from_another_working_directory(tmp_path, monkeypatch):
    assert _run(tmp_path / "m", "--net", "single") == 0
    (tmp_path / "a").mkdir()
    common = ["--net", "single", "--demand", "P1", "--controllers", "dqn", "max_pressure", "--runs", "2",
              "--horizon", "60", "--workers", "1", "--no-progress"]  # fmt: skip
    monkeypatch.chdir(tmp_path / "a")
    assert evaluate_cli.main([*common, "--set", 'dqn.checkpoint="../m/model.pt"', "--out", "../eval"]) == 0
    before = (tmp_path / "eval" / "episodes.csv").read_text()
    monkeypatch.chdir(tmp_path)
    assert evaluate_cli.main([*common, "--set", 'dqn.checkpoint="m/model.pt"', "--out", "eval"]) == 0
    assert (tmp_path / "eval" / "episodes.csv").read_text() == before  # resumed: nothing re-run


def _config(tmp_path, episodes):
    dqn = DQNConfig(batch_size=8, buffer_size=64)
    return TrainConfig(
        episodes=episodes, env_options={"horizon": 60}, dqn=dqn, checkpoint=tmp_path / "model.pt", seed=1
    )


def test_an_unreadable_checkpoint_resumes_from_the_previous_one(tmp_path, capsys):
    straight = train(_config(tmp_path / "straight", 3))
    train(_config(tmp_path, 2))
    assert previous_checkpoint(tmp_path / "model.pt").is_file()
    (tmp_path / "model.pt").write_bytes(b"")  # a power loss before the data reached the disk
    resumed = train(_config(tmp_path, 3))
    assert "resuming from the previous checkpoint" in capsys.readouterr().err
    assert resumed.episode == 3
    for a, b in zip(straight.q.state_dict().values(), resumed.q.state_dict().values(), strict=True):
        assert torch.equal(a, b)  # episode 2 trained again from episode 1: the same model


def test_a_failed_write_leaves_the_target_and_no_temporary_file(tmp_path):
    target = tmp_path / "model.pt"
    target.write_text("old")

    def broken(tmp):
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(target, broken)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["model.pt"]


@pytest.mark.skipif(os.name != "posix", reason="tells a dead writer by its pid (POSIX)")
def test_a_temporary_file_a_killed_writer_left_is_removed_by_the_next_write(tmp_path):
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True)
    dead = tmp_path / f".model.pt.{int(gone.stdout)}.tmp"  # what kill -9 mid-write leaves
    alive = tmp_path / f".model.pt.{os.getppid()}.tmp"  # another process writing right now
    other = tmp_path / f".model.prev.pt.{int(gone.stdout)}.tmp"  # another file's: not this write's
    for tmp in (dead, alive, other):
        tmp.write_bytes(b"")
    atomic_write(tmp_path / "model.pt", lambda tmp: tmp.write_text("new"))
    assert sorted(os.listdir(tmp_path)) == sorted(["model.pt", alive.name, other.name])


def test_run_says_how_many_episodes_the_model_holds(tmp_path, capsys):
    assert _run(tmp_path, "--net", "single", "--episodes", "3") == 0
    capsys.readouterr()
    assert _run(tmp_path, "--net", "single", "--episodes", "2") == 0
    assert "3 training episodes" in capsys.readouterr().out


def test_an_identity_older_than_an_env_option_compares_with_the_options_default(tmp_path):
    """A checkpoint written before ``timing`` existed was trained with its default ``paper``:
    resuming it with the default goes on, with ``fixed_step`` it is refused, naming both."""
    config = TrainConfig(checkpoint=tmp_path / "model.pt")
    old = {"seed": 0, "env": {"delta": 10, "yellow": 3}}
    same = {"seed": 0, "env": {"delta": 10, "yellow": 3, "timing": "paper", "upstream": 0.0}}
    check_identity(old, {**same, "overlap_learning": False, "validation_metric": "avg_queue"}, config)
    with pytest.raises(ValueError, match=r"env.timing: 'paper' -> 'fixed_step'"):
        check_identity(old, {**same, "env": {**same["env"], "timing": "fixed_step"}}, config)


def test_an_identity_older_than_a_hyper_parameter_compares_with_its_default(tmp_path):
    """A checkpoint written before the learning-rate schedule existed trained at a constant
    rate: resuming it without a schedule goes on, with one it is refused, naming it."""
    config = TrainConfig(checkpoint=tmp_path / "model.pt")
    old = {"seed": 0, "dqn": {"gamma": 0.99, "learning_rate": 0.001}}
    schedule = {"lr_end": None, "lr_decay_decisions": 36000}  # the defaults
    now = {"seed": 0, "dqn": {"gamma": 0.99, "learning_rate": 0.001, **schedule}}
    check_identity(old, now, config)
    with pytest.raises(ValueError, match=r"dqn.lr_end: None -> 0.0001"):
        check_identity(old, {**now, "dqn": {**now["dqn"], "lr_end": 1e-4}}, config)
    with pytest.raises(ValueError, match=r"dqn.gamma: 0.99 -> 0.95"):
        check_identity(old, {**now, "dqn": {**now["dqn"], "gamma": 0.95}}, config)


_HOLD = (
    "import sys, time; from marl_tsc.files import output_folder; "
    "output_folder(sys.argv[1]); print('locked', flush=True); time.sleep(120)"
)


def test_a_second_run_into_a_folder_in_use_is_refused_before_any_work(tmp_path, capsys):
    """Two runs into one --out: the second is refused at once, naming the folder and the
    process that holds it; once that process is killed (-9), the lock is free and taken over."""
    out = tmp_path / "X"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert _run(out, "--net", "single") == 2
        err = capsys.readouterr().err
        assert f"--out {out} is in use by process {holder.pid}" in err and "choose another folder" in err
        assert sorted(p.name for p in out.iterdir()) == [".marl_tsc.lock"]  # no work was done
        assert evaluate_cli.main(["--net", "single", "--controllers", "fixed", *TINY, "--out", str(out)]) == 2
        assert replicate.main(["--quick", "--out", str(out), "--no-progress"]) == 2
    finally:
        holder.kill()
        holder.wait()
    assert _run(out, "--net", "single") == 0  # the dead holder's lock is taken over
    assert (out / "model.pt").is_file()


def test_one_process_may_write_into_its_own_folder_twice_and_frees_it_at_the_end(tmp_path):
    """A command called twice in one process (a resume, a test) reuses its own lock, and a
    command that ended leaves its folder free for another process."""
    from marl_tsc.files import output_folder
    from marl_tsc.locks import release_folder

    assert output_folder(tmp_path / "Y") == output_folder(tmp_path / "Y") == tmp_path / "Y"
    release_folder(tmp_path / "Y")
    out = tmp_path / "run"
    assert _run(out, "--net", "single") == 0 and _run(out, "--net", "single") == 0
    other = subprocess.run([sys.executable, "-c", _HOLD.replace("time.sleep(120)", "pass"), str(out)])
    assert other.returncode == 0  # the folder is free once the command returned


def _truncate(path, size=1000):
    with open(path, "r+b") as handle:
        handle.truncate(size)


def test_a_truncated_checkpoint_falls_back_to_the_previous_one_naming_both(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(out, "--net", "single", "--episodes", "2") == 0
    _truncate(out / "model.pt")  # a partial write: more than nothing, less than a checkpoint
    assert _run(out, "--net", "single", "--episodes", "3") == 0
    err = capsys.readouterr().err
    assert f"warning: {out / 'model.pt'} is not a marl_tsc checkpoint (truncated" in err
    assert f"resuming from the previous checkpoint {out / 'model.prev.pt'} (1 episodes)" in err
    assert "Error" not in err.split("truncated")[0]  # no torch internals before the cause


def test_two_bad_checkpoints_name_the_folder_and_how_to_start_over(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(out, "--net", "single", "--episodes", "2") == 0
    _truncate(out / "model.pt")
    (out / "model.prev.pt").write_bytes(b"")
    assert _run(out, "--net", "single", "--episodes", "3") == 2
    err = capsys.readouterr().err
    assert f"neither model.pt nor model.prev.pt in {out} is a readable checkpoint" in err
    assert f"To train this model anew, remove both files (or the folder {out})" in err
    assert "Traceback" not in err


def test_a_full_disk_names_the_file_and_the_cause_and_leaves_nothing_half_written(
    tmp_path, capsys, monkeypatch
):
    """torch's zip writer says a full disk as `[enforce fail at inline_container.cc] unexpected
    pos`: simulated without root by a torch.save that writes part of the file, then fails so."""
    import collections

    from marl_tsc import files, learner

    def full_disk_save(state, target):
        Path(target).write_bytes(b"x" * 4096)
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 126144 vs 126064")

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(learner.torch, "save", full_disk_save)
    monkeypatch.setattr(files.shutil, "disk_usage", lambda folder: usage(6 << 20, 6 << 20, 0))
    out = tmp_path / "run"
    assert _run(out, "--net", "single") == 2
    err = capsys.readouterr().err
    assert re.search(
        rf"cannot write {re.escape(str(out))}/model[.a-z]*(/[0-9-]+\.)?pt: "
        "no space left on the device; 0 bytes free",
        err,
    )  # the first write: a checkpoint's replay segment, or a model
    assert "inline_container" not in err and "Traceback" not in err
    assert not [p.name for p in out.rglob("*") if p.name.endswith(".tmp") or p.suffix == ".pt"]


def test_a_file_system_error_names_the_path_and_the_cause(tmp_path):
    import errno

    from marl_tsc.files import write_text

    def no_space(tmp):
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(
        OSError, match=r"cannot write .*report.md: No space left on device; \d+ bytes free"
    ) as raised:
        atomic_write(tmp_path / "report.md", no_space)
    assert raised.value.errno == errno.ENOSPC and os.listdir(tmp_path) == []
    (tmp_path / "ro").mkdir()
    os.chmod(tmp_path / "ro", 0o500)
    try:
        if os.geteuid() != 0:  # root writes anywhere: the permission case needs a user
            with pytest.raises(OSError, match=r"cannot write .*ro/a.txt: Permission denied"):
                write_text(tmp_path / "ro" / "a.txt", "a")
    finally:
        os.chmod(tmp_path / "ro", 0o700)


def _parent(pid):
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def _alive(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[-1].split()[0] != "Z"  # a zombie has ended


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads the process tree from /proc")
@pytest.mark.parametrize("stop", ["SIGTERM", "SIGHUP"])
def test_a_signal_stops_every_worker_and_the_run_resumes_exactly(tmp_path, stop):
    """SIGTERM or SIGHUP to an evaluation on a local pool: within seconds no process of its tree
    runs, the forked episode processes below the workers included (they ran to the end of their
    episode before). Run again after SIGTERM, it finishes the rows an uninterrupted run has."""
    import signal
    import time

    from marl_tsc.signals import descendants

    command = [sys.executable, "-m", "marl_tsc.evaluate", "--net", "grid3x3", "--demand", "P1"]
    command += ["--controllers", "fixed", "max_pressure", "--runs", "2", "--horizon", "900"]
    command += ["--workers", "2", "--no-progress"]
    run = subprocess.Popen([*command, "--out", str(tmp_path / "X")], stderr=subprocess.PIPE, text=True)
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while True:  # until an episode runs in a process forked below a worker
            tree = descendants(run.pid)
            seen |= set(tree)
            if any(_parent(pid) not in (run.pid, None) for pid in tree):
                break
            assert run.poll() is None and time.monotonic() < deadline, "no episode started"
            time.sleep(0.02)
        run.send_signal(getattr(signal, stop))
        _, err = run.communicate(timeout=10)
        assert run.returncode == 128 + getattr(signal, stop)
        assert f"stopped by {stop}: every worker ended" in err and "Traceback" not in err
        time.sleep(1.0)
        assert not [pid for pid in seen if _alive(pid)]
    finally:
        run.kill()
    if stop != "SIGTERM":
        return  # the resume after SIGTERM stands for both: the same handler stops both
    again = subprocess.run([*command, "--out", str(tmp_path / "X")], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr[-2000:]
    straight = subprocess.run([*command, "--out", str(tmp_path / "straight")], capture_output=True, text=True)
    assert straight.returncode == 0, straight.stderr[-2000:]

    def rows(folder):
        keep = ("controller", "seed", "avg_queue", "delay", "throughput")
        with open(folder / "episodes.csv") as handle:
            return sorted(tuple(r[k] for k in keep) for r in csv.DictReader(handle))

    assert rows(tmp_path / "X") == rows(tmp_path / "straight")


RAY_CLUSTER = """
import time
import ray
ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
print(ray.get_runtime_context().gcs_address, flush=True)
time.sleep(600)
"""

RAY_DRIVER = """
import sys, time
from pathlib import Path
from marl_tsc.executor import RayPool
from marl_tsc.signals import stop_on_signals

def beat(path):
    while True:
        Path(path).write_text(str(time.time()))
        time.sleep(0.2)

stop_on_signals()
for outcome in RayPool(address=sys.argv[1]).run(beat, [sys.argv[2]]):
    pass
"""


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads the process tree from /proc")
def test_sigterm_cancels_the_commands_tasks_on_a_ray_cluster_it_joined(tmp_path):
    """A cluster the command joined runs its tasks outside the command's process tree: the
    command still stops with its own handler (before, ray.init's replaced it: exit status 1, no
    message), and Ray ends the tasks of the driver that ended."""
    import signal
    import time

    pytest.importorskip("ray")
    from marl_tsc.signals import descendants

    cluster = subprocess.Popen([sys.executable, "-c", RAY_CLUSTER], stdout=subprocess.PIPE, text=True)
    try:
        address = cluster.stdout.readline().strip()
        assert address, "the Ray cluster did not start"
        beat = tmp_path / "beat"
        driver = subprocess.Popen([sys.executable, "-c", RAY_DRIVER, address, str(beat)], cwd=ROOT)
        deadline = time.monotonic() + 120
        while not beat.exists():
            assert time.monotonic() < deadline and driver.poll() is None, "the task never started"
            time.sleep(0.2)
        driver.send_signal(signal.SIGTERM)
        assert driver.wait(timeout=60) == 128 + signal.SIGTERM  # marl_tsc's handler, not Ray's
        time.sleep(2)
        last = beat.read_text()
        time.sleep(2)
        assert beat.read_text() == last  # the task no longer runs on the cluster
    finally:
        for pid in [*descendants(cluster.pid), cluster.pid]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        cluster.wait()
