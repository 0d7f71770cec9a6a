"""Training checkpoints that write what changed: the replay memory as append-only segments."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from marl_tsc import learner as learner_module
from marl_tsc.dqn import DQNConfig, ReplayBuffer
from marl_tsc.learner import (
    Learner,
    load_checkpoint,
    load_resumable,
    previous_checkpoint,
    save_checkpoint,
    save_model,
    save_state,
)
from marl_tsc.replay_store import live_segments, segment_name

SLOTS = 10  # buffer_size 20 over 2 agents


def _learner(seed: int = 0) -> Learner:
    return Learner(3, 4, 2, DQNConfig(buffer_size=2 * SLOTS, batch_size=4), seed)


def _add(learner: Learner, steps: int) -> None:
    for _ in range(steps):
        step = learner.buffer.added
        obs = np.full((2, 3), step, np.float32)
        mask = np.ones((2, 4), np.int8)
        learner.buffer.add(
            obs, np.array([step % 4, 1]), np.full(2, step, np.float32), obs + 1, np.zeros(2), mask
        )


def _segments(folder) -> list[str]:
    return sorted(p.name for p in folder.glob("*.pt"))


def _restored(path) -> Learner:
    restored = _learner(seed=1)
    restored.load_state_dict(load_checkpoint(path))
    return restored


def _same_memory(a: ReplayBuffer, b: ReplayBuffer) -> bool:
    keys = (*ReplayBuffer.ARRAYS, "pos", "full", "added")
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in keys)


def test_each_checkpoint_adds_the_new_steps_and_drops_what_the_ring_overwrote(tmp_path):
    path, folder = tmp_path / "model.pt", tmp_path / "model.replay"
    learner = _learner()
    _add(learner, 7)
    save_checkpoint(learner, path, keep_previous=True)
    assert _segments(folder) == [segment_name(0, 7)]
    assert "obs" not in load_checkpoint(path)["buffer"]  # the arrays are not in the checkpoint
    _add(learner, 6)  # 13 steps: the ring has wrapped over steps 0-2
    save_checkpoint(learner, path, keep_previous=True)
    assert load_checkpoint(path)["buffer"]["segments"] == [segment_name(0, 7), segment_name(7, 13)]
    assert _same_memory(_restored(path).buffer, learner.buffer)
    _add(learner, 10)  # steps 13-22 fill every slot: the older segments hold nothing live
    save_checkpoint(learner, path, keep_previous=True)
    assert load_checkpoint(path)["buffer"]["segments"] == [segment_name(13, 23)]
    assert _segments(folder) == [segment_name(0, 7), segment_name(7, 13), segment_name(13, 23)]  # prev's
    assert _same_memory(_restored(path).buffer, learner.buffer)
    assert _same_memory(_restored(previous_checkpoint(path)).buffer, _learner_after(13))
    _add(learner, 25)  # more than the ring between two checkpoints: one segment of its slots
    save_checkpoint(learner, path, keep_previous=True)
    assert _segments(folder) == [segment_name(13, 23), segment_name(38, 48)]
    assert _same_memory(_restored(path).buffer, learner.buffer)


def _learner_after(steps: int) -> ReplayBuffer:
    learner = _learner()
    _add(learner, steps)
    return learner.buffer


def test_a_checkpoint_writes_the_episode_not_the_memory(tmp_path):
    learner = Learner(20, 4, 2, DQNConfig(buffer_size=20_000, batch_size=4), 0)
    _fill(learner, 2000)
    save_checkpoint(learner, tmp_path / "model.pt", keep_previous=True)
    before = {p.stat().st_ino for p in tmp_path.rglob("*.pt")}
    _fill(learner, 100)
    save_checkpoint(learner, tmp_path / "model.pt", keep_previous=True)
    new = [p for p in tmp_path.rglob("*.pt") if p.stat().st_ino not in before]  # model.prev.pt: a rename
    memory = sum(getattr(learner.buffer, k).nbytes for k in ReplayBuffer.ARRAYS)  # 3.7 MB
    segment = sum(getattr(learner.buffer, k)[:100].nbytes for k in ReplayBuffer.ARRAYS)
    assert sorted(p.name for p in new) == ["000002000-000002100.pt", "model.pt"]
    assert sum(p.stat().st_size for p in new) < segment + 100_000 < memory / 10


def _fill(learner: Learner, steps: int) -> None:
    n = learner.n_agents
    obs = np.ones((n, learner.obs_dim), np.float32)
    for _ in range(steps):
        learner.buffer.add(obs, np.zeros(n), np.zeros(n), obs, np.zeros(n), np.ones((n, 4)))


def test_a_kill_before_the_checkpoint_or_before_the_clean_up_leaves_a_loadable_state(tmp_path, monkeypatch):
    path, folder = tmp_path / "model.pt", tmp_path / "model.replay"
    learner = _learner()
    _add(learner, 7)
    save_checkpoint(learner, path, keep_previous=True)
    kept = _learner_after(7)
    _add(learner, 12)
    real_save = torch.save

    def killed_at_the_checkpoint(state, target):  # the segment is on disk, the checkpoint is not
        if "q" in state:
            raise KeyboardInterrupt
        real_save(state, target)

    monkeypatch.setattr(torch, "save", killed_at_the_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(learner, path, keep_previous=True)
    monkeypatch.setattr(torch, "save", real_save)
    assert _segments(folder) == [segment_name(0, 7), segment_name(9, 19)]  # 7, 8 overwritten; unlisted
    assert _same_memory(_restored(path).buffer, kept)

    monkeypatch.setattr(learner_module, "remove_unlisted", lambda folder, keep: [])  # killed before it
    save_checkpoint(learner, path, keep_previous=True)
    assert _same_memory(_restored(path).buffer, learner.buffer)
    assert _same_memory(_restored(previous_checkpoint(path)).buffer, kept)


def test_a_missing_segment_falls_back_to_the_previous_checkpoint_naming_the_file(tmp_path, capsys):
    path, folder = tmp_path / "model.pt", tmp_path / "model.replay"
    learner = _learner()
    _add(learner, 4)
    save_checkpoint(learner, path, keep_previous=True)
    _add(learner, 4)
    learner.episode = 2
    save_checkpoint(learner, path, keep_previous=True)
    (folder / segment_name(4, 8)).unlink()
    with pytest.raises(
        ValueError, match=rf"needs replay segments that are not in {re.escape(str(folder))}: 000000004-"
    ):
        load_checkpoint(path)
    state = load_resumable(path)
    assert state["buffer"]["segments"] == [segment_name(0, 4)]
    assert "resuming from the previous checkpoint" in capsys.readouterr().err


def test_a_checkpoint_with_the_memory_inline_still_loads_and_resumes_into_segments(tmp_path):
    """Checkpoints written before segments hold the arrays (and no ``added``) in ``buffer``."""
    learner = _learner()
    _add(learner, 13)
    inline = {k: v for k, v in learner.buffer.state_dict().items() if k not in ("added", "slots")}
    save_state({**learner.state_dict(), "buffer": inline, "extra": {}}, tmp_path / "model.pt")
    restored = _restored(tmp_path / "model.pt")
    assert restored.buffer.added == SLOTS + 3  # a full ring at slot 3: the fewest steps for it
    for key in ReplayBuffer.ARRAYS:
        assert np.array_equal(getattr(restored.buffer, key), getattr(learner.buffer, key))
    save_checkpoint(restored, tmp_path / "model.pt", keep_previous=True)  # the whole ring, once
    assert _segments(tmp_path / "model.replay") == [segment_name(3, SLOTS + 3)]
    again = _restored(tmp_path / "model.pt")
    for key in ReplayBuffer.ARRAYS:
        assert np.array_equal(getattr(again.buffer, key), getattr(learner.buffer, key))


def test_a_kept_model_holds_the_model_alone(tmp_path):
    learner = _learner()
    _add(learner, 5)
    save_model(learner, tmp_path / "model.best.pt", {"env": {}})
    state = load_checkpoint(tmp_path / "model.best.pt")
    assert sorted(state) == ["config", "counters", "extra", "q", "shape"]
    assert not (tmp_path / "model.best.replay").exists()


def test_live_segments_keep_those_with_a_step_the_ring_still_holds():
    names = [segment_name(0, 4), segment_name(4, 9), segment_name(9, 12)]
    assert live_segments(names, added=12, slots=10) == names  # steps 2-11 live: 2 and 3 are in the first
    assert live_segments(names, added=14, slots=10) == names[1:]
    assert live_segments(names, added=19, slots=10) == names[2:]
