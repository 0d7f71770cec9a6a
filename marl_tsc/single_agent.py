"""A Gymnasium single-agent view of a one-junction scenario, for single-agent libraries.

    env = marl_tsc.gym_env(net="single", demand="P1")     # the paper intersection
    model = stable_baselines3.PPO("MlpPolicy", env).learn(10_000)

## Description
The paper's intersection (or any scenario with exactly one controlled junction) as a
``gymnasium.Env``: the :class:`~marl_tsc.env.TrafficSignalEnv` of the same arguments, with its one
agent's observation, action, reward and info. Every option of the multi-agent env applies.

## Spaces
| space       | what                                                                       |
|-------------|----------------------------------------------------------------------------|
| observation | the agent's (default ``Box(0, inf, (12,), float32)``: halting per lane)    |
| action      | ``Discrete(n)``: the junction's phases (the paper's 8 on its layout)       |

## Reward
The agent's reward (default ``queue_diff``: the decrease of halting vehicles between decisions).

## Episode end
``truncated`` at the horizon (never ``terminated``: the time limit is not a traffic state).
The last step's ``info["metrics"]`` holds the episode metrics of :mod:`marl_tsc.metrics`. The
key is not ``"episode"``, which Gymnasium's ``RecordEpisodeStatistics`` and Stable-Baselines3's
monitors write as ``{"r", "l", "t"}``.

## Action masks
``info["action_mask"]`` and :meth:`SingleJunctionEnv.action_masks` (sb3-contrib's
``MaskablePPO`` reads the latter) give the valid phases: all of them, except under env option
``min_green``, where a phase held for its minimum green is the only one. An action outside the
mask raises ValueError.

## Arguments
Those of :class:`~marl_tsc.env.TrafficSignalEnv` (``net``, ``demand``, ``seed``,
``route_files``, ``render_mode``, env options). A scenario with several junctions is refused:
use the PettingZoo env (:func:`marl_tsc.parallel_env`).
"""

from __future__ import annotations

from typing import Any, ClassVar, SupportsFloat

import gymnasium
import numpy as np

from marl_tsc.env import TrafficSignalEnv


class SingleJunctionEnv(gymnasium.Env):
    """The one agent of a :class:`~marl_tsc.env.TrafficSignalEnv` as a Gymnasium env (module
    docstring: spaces, reward, episode end, arguments)."""

    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array"]}

    def __init__(self, **env_kwargs: Any) -> None:
        self.env = TrafficSignalEnv(**env_kwargs)
        if len(self.env.possible_agents) != 1:
            raise ValueError(
                f"gym_env needs a scenario with one controlled junction; {self.env.scenario.name} has "
                f"{len(self.env.possible_agents)} ({self.env.possible_agents[:5]}): use marl_tsc.parallel_env"
            )
        (self.agent,) = self.env.possible_agents
        self.observation_space = self.env.observation_space(self.agent)
        self.action_space = self.env.action_space(self.agent)
        self.render_mode = self.env.render_mode
        self._mask = np.ones(self.action_space.n, dtype=np.int8)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        observations, infos = self.env.reset(seed=seed, options=options)
        return observations[self.agent], self._info(infos)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step({self.agent: action})
        agent = self.agent
        return observations[agent], rewards[agent], terminations[agent], truncations[agent], self._info(infos)

    def _info(self, infos: dict[str, dict]) -> dict:
        info = dict(infos[self.agent])
        info.pop("episode", None)  # wrappers (SB3's Monitor, RecordEpisodeStatistics) write their own
        self._mask = info["action_mask"]
        return info

    def action_masks(self) -> np.ndarray:
        """The valid actions now, bool, shape (n,): the last info's ``action_mask``."""
        return self._mask.astype(bool)

    def render(self) -> np.ndarray | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def gym_env(**env_kwargs: Any) -> SingleJunctionEnv:
    """``marl_tsc.gym_env(net="single", demand="P1")``: the Gymnasium single-agent view."""
    return SingleJunctionEnv(**env_kwargs)
