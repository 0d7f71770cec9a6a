"""Episode metrics against quantities read directly from SUMO every second."""

from __future__ import annotations

import pytest

from marl_tsc.sim import Simulation

LANES = [f"{a}-C_{i}" for a in "NESW" for i in range(3)]


@pytest.mark.usefixtures("stepwise")  # spies on every simulated second
def test_metrics_match_direct_per_second_queries(make_env, monkeypatch):
    seen = {"halting": 0, "departed": 0, "arrived": 0, "seconds": 0}
    original = Simulation.step

    def step(self):
        reading = original(self)
        api = self.api
        seen["halting"] += sum(api.lane.getLastStepHaltingNumber(lane) for lane in LANES)
        seen["departed"] += api.simulation.getDepartedNumber()
        seen["arrived"] += api.simulation.getArrivedNumber()
        seen["seconds"] += 1
        return reading

    monkeypatch.setattr(Simulation, "step", step)
    env = make_env(demand="P2", horizon=600)
    env.reset(seed=9)
    k = 0
    while env.agents:
        _, _, _, _, infos = env.step({"C": (k // 3) % 8})
        k += 1
    metrics = infos["C"]["metrics"]
    assert seen["seconds"] == 600
    assert metrics["avg_queue"] == pytest.approx(seen["halting"] / (600 * 12))
    assert metrics["avg_wait"] == pytest.approx(seen["halting"] / seen["departed"])
    assert metrics["throughput"] == seen["arrived"]
    assert metrics["departed"] == seen["departed"]
    assert metrics["time_loss"] > 0
