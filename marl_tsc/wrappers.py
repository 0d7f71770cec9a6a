"""Wrappers of the PettingZoo env for learners that cannot take action masks.

Learners that share one policy over every junction need one action space for all: the env's
padded view, ``parallel_env(..., action_spaces="padded")``. :class:`FoldInvalidActions` lets a
learner that ignores masks (Stable-Baselines3's PPO through SuperSuit, RLlib's default modules)
drive that view on a heterogeneous network, whose smaller junctions have fewer valid actions
than the padded action space: an action the agent's mask forbids is folded
onto a valid one, ``valid[action % len(valid)]``, so no invalid action reaches the env. The
policy is not made mask-aware (its logits for padded actions alias real phases); a learner that
takes masks (the shared DQN here, sb3-contrib's MaskablePPO) needs no wrapper.

:class:`MaskInObservations` moves each agent's mask into its observation (RLlib),
:class:`TensorInfos` gives every step's infos the same keys and fixed shapes (TorchRL, which
stores infos as tensors), and :class:`RecordEpisodes` writes episodes as videos from any loop.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils import BaseParallelWrapper

from marl_tsc.metrics import METRIC_NAMES
from marl_tsc.video import write_gif


class FoldInvalidActions(BaseParallelWrapper):
    """A ParallelEnv wrapper: invalid actions become valid ones (module docstring).

    Attributes:
        folded: actions this wrapper folded so far (all agents, all episodes).
        folded_in_process: actions folded by every instance in this process (vector envs such
            as SuperSuit's copy the env they are given).
    """

    folded_in_process = 0

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.folded = 0
        self._masks: dict[str, np.ndarray] = {}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        self._masks = {a: info["action_mask"] for a, info in infos.items()}
        return observations, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        valid_actions = {}
        for agent, action in actions.items():
            valid = np.flatnonzero(self._masks[agent])
            action = int(action)
            if not (0 <= action < len(self._masks[agent]) and self._masks[agent][action]):
                action = int(valid[action % len(valid)])
                self.folded += 1
                FoldInvalidActions.folded_in_process += 1
            valid_actions[agent] = action
        observations, rewards, terminations, truncations, infos = self.env.step(valid_actions)
        self._masks = {a: info["action_mask"] for a, info in infos.items()}
        return observations, rewards, terminations, truncations, infos


class MaskInObservations(BaseParallelWrapper):
    """A ParallelEnv wrapper for learners that read the mask from the observation (RLlib's
    ``ActionMaskingTorchRLModule``): each agent's observation becomes
    ``{"action_mask": float32 (n_actions,), "observations": the env's observation}``; the
    spaces are ``Dict`` spaces built once (the same objects on every call)."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self._spaces = {
            agent: spaces.Dict(
                {
                    "action_mask": spaces.Box(0.0, 1.0, (env.action_space(agent).n,), np.float32),
                    "observations": env.observation_space(agent),
                }
            )
            for agent in env.possible_agents
        }

    def observation_space(self, agent: str) -> Any:
        return self._spaces[agent]

    def _with_masks(self, observations: dict, infos: dict) -> dict:
        return {
            a: {"action_mask": infos[a]["action_mask"].astype(np.float32), "observations": obs}
            for a, obs in observations.items()
        }

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._with_masks(observations, infos), infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        return self._with_masks(observations, infos), rewards, terminations, truncations, infos


class TensorInfos(BaseParallelWrapper):
    """A ParallelEnv wrapper for learners that store infos as tensors of a fixed spec (TorchRL's
    ``PettingZooWrapper``, which infers the spec from the reset infos and fails on the
    episode-end dicts): every agent's info at every step, reset included, holds exactly

    | key | dtype, shape | |
    |---|---|---|
    | ``action_mask`` | int8, (n_actions,) | as the env's |
    | ``phase`` | float32, () | index of the current green, -1 while a SUMO program runs |
    | ``time`` | float32, () | simulation seconds |
    | ``episode_<metric>`` | float32, () | each metric of :mod:`marl_tsc.metrics`, NaN until the |
    |  |  | episode's last step (``episode_delay``: s/veh) |

    The metrics of the last finished episode are also kept in :attr:`last_metrics`.
    """

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.last_metrics: dict[str, float] = {}

    def _tensor_infos(self, infos: dict, metrics: dict[str, float] | None) -> dict:
        episode = {
            f"episode_{name}": np.float32(metrics[name] if metrics else np.nan) for name in METRIC_NAMES
        }
        return {
            a: {
                "action_mask": info["action_mask"],
                "phase": np.float32(info["phase"]),
                "time": np.float32(info["time"]),
                **episode,
            }
            for a, info in infos.items()
        }

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        return observations, self._tensor_infos(infos, None)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        metrics = next((info["metrics"] for info in infos.values() if "metrics" in info), None)
        if metrics is not None:
            self.last_metrics = dict(metrics)
        return observations, rewards, terminations, truncations, self._tensor_infos(infos, metrics)


class RecordEpisodes(BaseParallelWrapper):
    """A ParallelEnv wrapper that writes every ``every``-th episode (the first included) to
    ``folder/episode_{k:04d}.gif`` (k counts resets from 0): one frame at reset and one after
    every step, from ``env.render()``, so the env needs ``render_mode="rgb_array"`` (headless;
    :mod:`marl_tsc.drawing`). Works under any loop that drives a ParallelEnv (SuperSuit, RLlib,
    TorchRL, your own); give each copy of a vector env its own folder.

    Attributes:
        written: the video files written so far.
    """

    def __init__(self, env: Any, folder: Path | str, every: int = 1, fps: float = 5.0) -> None:
        if getattr(env, "render_mode", None) != "rgb_array":
            raise ValueError(
                f"RecordEpisodes needs an env made with render_mode='rgb_array'; got "
                f"{getattr(env, 'render_mode', None)!r}"
            )
        if every < 1:
            raise ValueError(f"RecordEpisodes: every must be >= 1 episode; got {every}")
        super().__init__(env)
        self.folder, self.every, self.fps = Path(folder), every, fps
        self.written: list[Path] = []
        self._episode = -1
        self._frames: list[np.ndarray] | None = None

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        self._episode += 1
        self._frames = [self.env.render()] if self._episode % self.every == 0 else None
        return observations, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if self._frames is not None:
            self._frames.append(self.env.render())
            if all(terminations[a] or truncations[a] for a in terminations):
                path = self.folder / f"episode_{self._episode:04d}.gif"
                self.written.append(write_gif(path, self._frames, self.fps))
                self._frames = None
        return observations, rewards, terminations, truncations, infos
