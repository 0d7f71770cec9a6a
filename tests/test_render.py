"""Rendering: rgb_array frames drawn with no display from the same libsumo episode; sumo-gui
for human mode says what it needs."""

from __future__ import annotations

import numpy as np
import pytest

from marl_tsc.env import TrafficSignalEnv
from marl_tsc.run import main as run_main
from marl_tsc.sim import SimulationError

ACTIONS = [1, 1, 0, 2, 3, 3, 0]


def _episode(render_mode):
    env = TrafficSignalEnv(net="single", demand="P1", horizon=70, render_mode=render_mode)
    frames, observations = [], []
    try:
        obs, _ = env.reset(seed=4)
        observations.append(obs["C"])
        for action in ACTIONS:
            obs, *_ = env.step({"C": action})
            observations.append(obs["C"])
            frames.append(env.render())
            if not env.agents:
                break
        return env.metrics if env.agents else None, observations, frames
    finally:
        env.close()


def test_rgb_array_frames_change_and_the_traffic_equals_the_fast_path(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)  # no X server is used
    _, fast, none_frames = _episode(None)
    assert all(f is None for f in none_frames)
    _, drawn, frames = _episode("rgb_array")
    assert [o.tolist() for o in drawn] == [o.tolist() for o in fast]  # the same simulation
    assert len(frames) == 6 and all(f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3 for f in frames)
    assert all(f.std() > 0 for f in frames)  # not blank
    assert any(not np.array_equal(frames[0], f) for f in frames[1:])  # vehicles move


def test_unsupported_render_mode_lists_the_supported_ones():
    with pytest.raises(
        ValueError, match=r"unsupported render_mode 'ansi'; supported: \['human', 'rgb_array'\]"
    ):
        TrafficSignalEnv(render_mode="ansi")


def test_human_mode_without_a_display_says_what_to_do(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    env = TrafficSignalEnv(horizon=20, render_mode="human")
    with pytest.raises(SimulationError, match=r"sumo-gui needs a display: set DISPLAY.*xvfb"):
        env.reset(seed=0)
    env.close()


def test_run_gui_without_a_display_fails_before_training(monkeypatch, capsys, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    assert run_main(["--net", "single", "--gui", "--out", str(tmp_path)]) == 2
    assert "sumo-gui needs a display" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_frames_show_vehicles_and_signal_states(monkeypatch):
    """A frame is drawn from the simulation: more vehicles, more vehicle-blue pixels; the
    signal marks show the lights' states (green pixels while a phase is green)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    env = TrafficSignalEnv(net="single", demand="P1", horizon=300, render_mode="rgb_array")
    env.reset(seed=1)
    blue = lambda f: int(((f[..., 2] > 120) & (f[..., 0] < 60)).sum())  # noqa: E731
    green = lambda f: int(((f[..., 1] > 150) & (f[..., 0] < 40) & (f[..., 2] < 40)).sum())  # noqa: E731
    first = env.render()
    for _ in range(10):
        env.step({"C": 0})  # NS_through green throughout: E-W traffic queues
    later = env.render()
    env.close()
    assert first.shape == (640, 640, 3) and first.dtype == np.uint8
    red = lambda f: int(((f[..., 0] > 180) & (f[..., 1] < 40) & (f[..., 2] < 40)).sum())  # noqa: E731
    assert blue(later) > blue(first)  # vehicles entered and queued
    assert green(later) > 0 and red(later) > 0  # NS green, EW red


def test_record_episodes_writes_every_chosen_episode_as_a_gif(tmp_path, monkeypatch):
    from PIL import Image

    from marl_tsc.wrappers import RecordEpisodes

    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        RecordEpisodes(TrafficSignalEnv(net="single", demand="P1", horizon=30), tmp_path)
    env = RecordEpisodes(
        TrafficSignalEnv(net="single", demand="P1", horizon=30, render_mode="rgb_array"), tmp_path, every=2
    )
    steps = []
    for episode in range(3):
        env.reset(seed=episode)
        n = 0
        while env.agents:
            env.step({"C": n % 2})
            n += 1
        steps.append(n)
    env.close()
    assert [p.name for p in env.written] == ["episode_0000.gif", "episode_0002.gif"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_0000.gif", "episode_0002.gif"]
    for path, n in zip(env.written, steps[::2], strict=True):
        with Image.open(path) as gif:
            assert gif.n_frames == n + 1 and gif.size == (640, 640)  # reset + every step
