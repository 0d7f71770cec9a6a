"""Shared fixtures: real SUMO through libsumo, on the paper intersection and tiny networks."""

from __future__ import annotations

from pathlib import Path

import pytest

import marl_tsc

ROOT = Path(__file__).resolve().parent.parent
SINGLE = ROOT / "networks" / "single"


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
