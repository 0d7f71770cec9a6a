"""Shared fixtures: real SUMO through libsumo, on the paper intersection and tiny networks."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

import marl_tsc
from marl_tsc.sim import Simulation, StepTotals

ROOT = Path(__file__).resolve().parent.parent
SINGLE = ROOT / "networks" / "single"
SCENARIOS = ROOT.parent / "shared" / "scenarios"
"""RESCO's city scenarios beside the checkout (cologne1, cologne3, ingolstadt7); the tests that
need them skip with ``NO_SCENARIOS`` where the folder is absent (a fresh machine)."""
NO_SCENARIOS = "needs RESCO's cities in ../shared/scenarios (absent here); docs/scenarios.md"
COLOGNE3 = SCENARIOS / "cologne3" / "cologne3.sumocfg"
ABLATION_CITIES = ROOT / "experiments" / "ablation_cities"
"""The city ablation's presets, the lineage of preset ``city`` among them (they run by path)."""


SLOW_FIRST = (
    "tests/test_benchmark.py::test_summary_has_every_controller",  # group benchmark_run, ~3 min
    "tests/test_experiments.py::test_seed_sweep",  # group experiments_replication, ~2 min
    "tests/test_replicate.py",  # group replicate, ~1.5 min
    "tests/test_benchmark.py::test_the_benchmark_on_ray",
    "tests/test_reliability.py::test_a_signal_stops_every_worker",
    "tests/test_reliability.py::test_sigterm_cancels_the_commands_tasks_on_a_ray_cluster",
    "tests/test_benchmark.py::test_the_tuning_runs_in_the_trainings_pool",
    "tests/test_docs.py::test_quick_block_runs[docs/experiments.md#0]",
    "tests/test_rollouts.py::test_a_city_training_repeats_itself",
    "tests/test_docs.py::test_quick_block_runs[docs/interop.md#4]",
    "tests/test_docs.py::test_quick_block_runs[docs/getting-started.md#2]",
)
"""The longest tests and xdist groups (as measured under ``make test``), run first."""


def pytest_collection_modifyitems(config, items):
    """Start the longest tests and groups first, so that under pytest-xdist (``make test``) none
    of them starts last while the other cores run out of work; the rest keep their order. Every
    worker collects the same order, as xdist requires."""

    def rank(item) -> int:
        return next(
            (i for i, prefix in enumerate(SLOW_FIRST) if item.nodeid.startswith(prefix)), len(SLOW_FIRST)
        )

    items.sort(key=rank)


@pytest.fixture(scope="session", autouse=True)
def _sb3_logs_in_pytests_folder(tmp_path_factory):
    """SB3's ``learn`` makes a log folder, by default ``$TMPDIR/SB3-<date>``, one per call, left
    behind; every call of the session (in the tests, the docs' examples and their subprocesses)
    puts it among pytest's temporary folders instead."""
    with pytest.MonkeyPatch.context() as patch:  # the session-wide form of ``monkeypatch``
        patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3")))
        yield


@pytest.fixture
def make_env():
    """Factory for envs that are always closed after the test."""
    made = []

    def make(**kwargs):
        env = marl_tsc.parallel_env(**kwargs)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()


def two_standing_pairs(tmp_path: Path, make_env, **options):
    """The paper intersection with no demand and four standing vehicles (150-m lanes): two
    10-20 m before the east stop line, two 130-140 m before the north one. Returns ``(env,
    infos)`` after one simulation step."""
    empty = tmp_path / "none.rou.xml"
    empty.write_text("<routes/>")
    env = make_env(net=str(SINGLE / "single.net.xml"), route_files=[str(empty)], horizon=60, **options)
    _, infos = env.reset(seed=0)
    api = env.simulation.api
    api.route.add("ew", ["E-C", "C-W"])
    api.route.add("ns", ["N-C", "C-S"])
    for vid, route, position in (("e1", "ew", 140), ("e2", "ew", 130), ("n1", "ns", 10), ("n2", "ns", 20)):
        api.vehicle.add(vid, route, departLane="1", departPos=str(position), departSpeed="0")
    env.simulation.step()
    return env, infos


@pytest.fixture
def stepwise(monkeypatch):
    """Every simulation advances through ``Simulation.step``, once per second, so that a test can
    spy on every simulated second; the env's fused ``advance`` gives the same totals
    (tests/test_sim.py::test_advance_sums_what_step_reads_every_second)."""

    def advance(self, seconds):
        totals = StepTotals()
        for _ in range(seconds):
            totals.merge(StepTotals.of_second(self.step()))
        return totals

    monkeypatch.setattr(Simulation, "advance", advance)


@pytest.fixture(scope="session")
def ray_instance():
    if importlib.util.find_spec("ray") is None:
        pytest.skip("ray is not installed")
    import ray

    tests = str(Path(__file__).resolve().parent)  # workers import this module's task functions
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": tests}},
    )
    yield ray
    ray.shutdown()
