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
