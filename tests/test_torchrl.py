"""TorchRL's PettingZooWrapper on the env (marl_tsc.torchrl_env): specs, masks, episode metrics
on the heterogeneous `mixed` network (BenchMARL's training: tests/test_benchmarl.py)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from marl_tsc.torchrl_env import GROUP, max_decisions, torchrl_env  # noqa: E402

ENV = {"net": "mixed", "demand": "P1", "horizon": 200}


def test_torchrl_env_specs_masks_and_episode_metrics():
    from torchrl.envs.utils import check_env_specs

    env = torchrl_env(**ENV)
    check_env_specs(env)
    rollout = env.rollout(max_decisions(env) + 5, break_when_any_done=True)
    env.close()
    masks = rollout[GROUP, "action_mask"]
    actions = rollout[GROUP, "action"]
    assert masks.shape[1:] == (3, 8) and not masks.all(), "mixed pads its smaller junctions"
    assert masks.gather(-1, actions.unsqueeze(-1)).all(), "random actions follow the masks"
    delay = rollout["next", GROUP, "info", "episode_delay"]
    assert rollout["next", "done"][-1].all() and not rollout["next", "done"][:-1].any()
    assert torch.isnan(delay[:-1]).all(), "metrics appear at the episode's end only"
    assert torch.isfinite(delay[-1]).all() and delay[-1].min() > 0
