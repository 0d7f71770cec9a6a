"""The simulator layer: subscriptions, the one-simulation-per-process guard, SUMO_HOME."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from marl_tsc.sim import SimConfig, Simulation, SimulationAlreadyRunning
from tests.conftest import ROOT, SINGLE

LANES = tuple(f"{a}-C_{i}" for a in "NESW" for i in range(3))


def _config(seed=0, **kwargs):
    return SimConfig(SINGLE / "single.net.xml", (SINGLE / "P1.rou.xml",), seed=seed, lanes=LANES, **kwargs)


@pytest.mark.parametrize(
    "groups",
    [
        {"queue_edges": ("N-C", "E-C", "S-C", "W-C")},
        {"queue_edges": ("N-C", "E-C"), "queue_lanes": tuple(f"{a}-C_{i}" for a in "SW" for i in range(3))},
    ],
)
def test_subscription_reads_equal_direct_queries(groups):
    with Simulation(_config(**groups)) as sim:
        busy = 0
        for _ in range(400):
            counts = sim.step()
            api = sim.api
            halting = [api.lane.getLastStepHaltingNumber(lane) for lane in LANES]
            vehicles = [api.lane.getLastStepVehicleNumber(lane) for lane in LANES]
            assert counts.queue == sum(halting)
            assert counts.departed == api.simulation.getDepartedNumber()
            assert counts.arrived == api.simulation.getArrivedNumber()
            lanes = sim.read_lanes()
            assert lanes.halting.tolist() == halting
            assert lanes.vehicles.tolist() == vehicles
            busy += counts.queue > 0
        assert counts.time == 400.0 == lanes.time
        assert busy > 50  # the comparison saw real queues


def test_advance_sums_what_step_reads_every_second():
    """The env's fused loop (advance) gives the per-second reads' totals, in uneven chunks."""
    groups = {
        "queue_edges": ("N-C", "E-C"),
        "queue_lanes": tuple(f"{a}-C_{i}" for a in "SW" for i in range(3)),
    }
    with Simulation(_config(seed=3, **groups)) as sim:
        per_second = [sim.step() for _ in range(450)]
    with Simulation(_config(seed=3, **groups)) as sim:
        chunks = [sim.advance(n) for n in (0, 1, 7, 150, 292)]
        assert sim.time() == 450.0 and sim.stepping_s > 0
    assert [c.seconds for c in chunks] == [0, 1, 7, 150, 292]
    assert sum(c.halting_vehicle_seconds for c in chunks) == sum(c.queue for c in per_second) > 1000
    assert chunks[-1].last_queue == per_second[-1].queue and chunks[0].last_queue == 0
    for name in ("departed", "arrived", "teleports", "collisions"):
        assert sum(getattr(c, name) for c in chunks) == sum(getattr(p, name) for p in per_second), name
    assert sum(c.departed for c in chunks) > 100


def test_second_simulation_in_a_process_is_refused(make_env):
    first = Simulation(_config()).start()
    try:
        with pytest.raises(SimulationAlreadyRunning, match="one simulation per process"):
            Simulation(_config(1)).start()
        strict = make_env(backend="libsumo")
        with pytest.raises(SimulationAlreadyRunning):
            strict.reset()
        fallback = make_env(horizon=20)  # backend "auto": this env runs SUMO through TraCI instead
        with pytest.warns(UserWarning, match="runs SUMO through TraCI"):
            fallback.reset(seed=0)
        assert fallback.simulation.config.backend == "traci"
        fallback.close()
        first.step()  # the first simulation is untouched
        assert first.time() == 1.0
    finally:
        first.close()
    with Simulation(_config(1)) as again:
        assert again.step().time == 1.0


def test_close_is_idempotent_and_frees_the_process():
    sim = Simulation(_config()).start()
    sim.close()
    sim.close()
    assert not sim.running
    with Simulation(_config()) as other:
        assert other.running


def test_sumo_home_comes_from_the_wheel_and_import_starts_nothing():
    env = {k: v for k, v in os.environ.items() if k != "SUMO_HOME"}
    code = (
        "import sys, marl_tsc, marl_tsc.env\n"
        "assert 'libsumo' not in sys.modules, 'libsumo imported at import time'\n"
        "env = marl_tsc.parallel_env(horizon=20); env.reset(seed=0)\n"
        "import os, sumo; assert os.environ['SUMO_HOME'] == sumo.SUMO_HOME\n"
        "env.close(); print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


def test_readings_are_numpy_arrays():
    with Simulation(_config()) as sim:
        sim.step()
        reading = sim.read_lanes()
        assert isinstance(reading.halting, np.ndarray) and reading.halting.shape == (12,)
