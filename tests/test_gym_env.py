"""The Gymnasium single-agent view: Gymnasium's env checker, and Stable-Baselines3 training on
it (the sb3 extra) with its episode statistics intact."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marl_tsc


def test_the_single_agent_view_passes_gymnasiums_checker_and_equals_the_parallel_env():
    env = marl_tsc.gym_env(net="single", demand="P1", horizon=120)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    env.close()  # one libsumo simulation per process: close before the other one starts
    parallel = marl_tsc.parallel_env(net="single", demand="P1", horizon=120)
    observations, _ = parallel.reset(seed=3)
    parallel.close()
    assert obs.tolist() == observations["C"].tolist() and info["action_mask"].sum() == 8


def test_the_last_info_holds_metrics_not_episode():
    env = marl_tsc.gym_env(net="single", horizon=60)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(0)
        assert not terminated and isinstance(reward, float)
    env.close()
    assert "episode" not in info and info["metrics"]["seconds"] == 60


def test_action_masks_follow_the_minimum_green():
    """sb3-contrib's MaskablePPO reads ``action_masks()``: under ``min_green`` a change holds
    the new phase alone for one 5-s step, then every phase is valid again."""
    env = marl_tsc.gym_env(net="single", horizon=60, timing="fixed_step", delta=5, yellow=2, min_green=5.0)
    _, info = env.reset(seed=0)
    assert env.action_masks().all() and info["action_mask"].all()
    env.step(1)
    assert env.action_masks().tolist() == [False, True, *[False] * 6]
    with pytest.raises(ValueError, match="min_green"):
        env.step(0)
    env.step(1)
    assert env.action_masks().all()
    env.close()


def test_a_network_of_several_junctions_is_refused():
    with pytest.raises(
        ValueError, match=r"gym_env needs a scenario with one controlled junction; grid2x2/P1 has 4"
    ):
        marl_tsc.gym_env(net="grid2x2")


@pytest.mark.parametrize("algorithm", ["DQN", "PPO"])
def test_stable_baselines3_trains_on_the_paper_intersection(algorithm):
    sb3 = pytest.importorskip("stable_baselines3", reason="the sb3 extra is not installed")
    env = marl_tsc.gym_env(net="single", demand="P1", horizon=120)
    settings = {"DQN": {"learning_starts": 10, "buffer_size": 500}, "PPO": {"n_steps": 32, "batch_size": 16}}
    model = getattr(sb3, algorithm)("MlpPolicy", env, seed=0, device="cpu", **settings[algorithm])
    model.learn(total_timesteps=64)
    episodes = list(model.ep_info_buffer)  # SB3's Monitor wrote {"r", "l", "t"}: no clash with ours
    assert episodes and all({"r", "l", "t"} <= set(e) and e["l"] >= 1 for e in episodes)
    action, _ = model.predict(np.zeros(12, np.float32), deterministic=True)
    assert env.action_space.contains(int(action))
    env.close()


@pytest.mark.parametrize("net", ["grid3x3", "mixed"])
def test_parameter_shared_ppo_through_supersuit_with_invalid_actions_folded(net):
    """SB3's PPO, one policy for every junction, through SuperSuit's vector env. On the
    heterogeneous `mixed` network, in the env's padded view (one action space for all), the
    T-junctions have 3 of 8 actions: the wrapper folds the others onto valid ones, and the env
    (which raises on an invalid action) sees none."""
    sb3 = pytest.importorskip("stable_baselines3", reason="the sb3 extra is not installed")
    ss = pytest.importorskip("supersuit", reason="the sb3 extra is not installed")
    from stable_baselines3.common.vec_env import VecMonitor

    from marl_tsc.wrappers import FoldInvalidActions

    FoldInvalidActions.folded_in_process = 0
    env = FoldInvalidActions(marl_tsc.parallel_env(net=net, horizon=120, action_spaces="padded"))
    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(env), 1, num_cpus=0, base_class="stable_baselines3"
    )
    vec = VecMonitor(vec)
    model = sb3.PPO("MlpPolicy", vec, n_steps=16, batch_size=16, device="cpu")
    model.learn(total_timesteps=256)
    vec.close()
    assert len(model.ep_info_buffer) > 0  # episodes ended and were counted
    if net == "mixed":
        assert FoldInvalidActions.folded_in_process > 0  # padded actions were chosen, and folded
    else:
        assert FoldInvalidActions.folded_in_process == 0  # every junction has the paper's 8 phases


def test_a_video_of_a_trained_sb3_policy_needs_no_display(tmp_path, monkeypatch):
    sb3 = pytest.importorskip("stable_baselines3", reason="the sb3 extra is not installed")
    from PIL import Image

    from marl_tsc.video import write_gif

    monkeypatch.delenv("DISPLAY", raising=False)
    env = marl_tsc.gym_env(net="single", demand="P1", horizon=120)
    model = sb3.PPO("MlpPolicy", env, n_steps=32, batch_size=16, seed=0, device="cpu").learn(64)
    env.close()
    show = marl_tsc.gym_env(net="single", demand="P1", horizon=60, render_mode="rgb_array")
    observation, _ = show.reset(seed=7)
    frames, done = [show.render()], False
    while not done:
        action, _ = model.predict(observation, deterministic=True)
        observation, _, terminated, truncated, _ = show.step(int(action))
        frames.append(show.render())
        done = terminated or truncated
    show.close()
    path = write_gif(tmp_path / "ppo.gif", frames)
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames) >= 4 and gif.size == (640, 640)
    with pytest.raises(ValueError, match="no frames"):
        write_gif(tmp_path / "empty.gif", [])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ppo.gif"]  # nothing half-written
