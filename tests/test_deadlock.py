"""The ``deadlocked`` metric: rings of standing vehicles, each waiting for the next."""

from __future__ import annotations

from pathlib import Path

import pytest

from marl_tsc.evaluation import episode_task, plan
from marl_tsc.presets import load_preset

COLOGNE3 = Path(__file__).resolve().parents[2] / "shared" / "scenarios" / "cologne3" / "cologne3.sumocfg"


def test_no_deadlock_on_the_paper_intersection(make_env):
    env = make_env(horizon=600)
    env.reset(seed=0)
    while env.agents:
        _, _, _, _, infos = env.step({"C": 0})  # one phase for 600 s: long queues, no ring
    metrics = infos["C"]["metrics"]
    assert metrics["deadlocked"] == 0 and metrics["final_queue"] > 10


def _lqf_on_cologne3(seed: int) -> dict:
    """One evaluation episode of cologne3 under tuned longest-queue-first, in the env of the
    city preset, as the evaluation runs it (in a fresh simulator): its row of metrics."""
    options = load_preset("resco_unblock_id").env
    (task,) = plan(str(COLOGNE3), None, ["lqf"], 1, seed, options, {"lqf": {"upstream": True}})
    return episode_task(task)


@pytest.mark.skipif(not COLOGNE3.is_file(), reason="../shared/scenarios is absent")
def test_cologne3_ring_of_u_turns_counts_as_deadlocked():
    """Evaluation seed 100005 under tuned lqf: four vehicles on the 10.76-m edges 241660955#13 /
    -241660955#13 (two waiting to U-turn one way, one U-turning the other way inside junction
    360084, one behind it) stand in a ring from about 27150 s to the end (docs/cities.md,
    "Junction deadlocks"); seed 100000 has no ring."""
    ringed, clear = _lqf_on_cologne3(100005), _lqf_on_cologne3(100000)
    assert ringed["deadlocked"] == 4 and ringed["delay"] > 60
    assert clear["deadlocked"] == 0 and clear["delay"] < 30
