"""A BenchMARL task of marl_tsc (optional extra ``benchmarl``), so BenchMARL's algorithms (MAPPO,
IPPO, QMIX, VDN, IQL, MASAC, ...) train on any marl_tsc network:

    task = marl_tsc_task(net="grid2x2", demand="P1", horizon=300)
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), ...).run()

The env is :func:`marl_tsc.torchrl_env.torchrl_env` (one group ``"junctions"``, action masks on;
BenchMARL's discrete-action algorithms apply the masks). ``marl_tsc_task``'s arguments are those
of :func:`marl_tsc.parallel_env`; ``seed`` is BenchMARL's (the experiment seed), which seeds the
first episode's SUMO run. One simulation per process holds for BenchMARL's collectors too: with
``on_policy_n_envs_per_worker`` > 1 and ``parallel_collection=False`` the extra copies run on
TraCI (slower; ``parallel_collection=True`` puts them in processes).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from marl_tsc.torchrl_env import GROUP, max_decisions, torchrl_env


class MarlTscTask(TaskClass):
    """BenchMARL's ``TaskClass`` for a marl_tsc scenario; ``config`` holds the env's arguments."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        config = dict(self.config)
        if seed is not None:
            config["seed"] = seed
        return lambda: torchrl_env(device=device, **config)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return max_decisions(env)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def _group_keys(self, env: EnvBase, keep: str) -> Composite | None:
        spec = env.observation_spec.clone()
        group = spec[GROUP]
        for key in list(group.keys()):
            if key != keep:
                del group[key]
        return None if group.is_empty() else spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._group_keys(env, "observation")

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return self._group_keys(env, "action_mask")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._group_keys(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        return "marl_tsc"


def marl_tsc_task(**env_kwargs: Any) -> MarlTscTask:
    """A BenchMARL task of ``marl_tsc.parallel_env(**env_kwargs)`` (module docstring); its name
    is the network's."""
    return MarlTscTask(name=str(env_kwargs.get("net", "single")).upper(), config=env_kwargs)
