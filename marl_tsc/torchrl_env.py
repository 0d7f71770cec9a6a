"""The env as a TorchRL ``EnvBase`` (optional extra ``torchrl``): ``torchrl_env(**kwargs)``.

TorchRL's ``PettingZooWrapper`` around :class:`marl_tsc.wrappers.TensorInfos` (TorchRL stores
infos as tensors of a spec fixed at reset), with every junction in one agent group
``"junctions"`` (the env's padded view, ``action_spaces="padded"``: observations and actions
padded, so all junctions share one spec), the
action masks on (``use_mask=True``: each step's ``("junctions", "action_mask")``, bool,
(n_junctions, max_actions), and the action spec's mask follow the env's), and categorical
actions. Shapes per step: ``("junctions", "observation")`` float32 (n_junctions, obs_size),
``("junctions", "action")`` int64 (n_junctions,), ``("junctions", "reward")`` float32
(n_junctions, 1); the episode's metrics are ``("junctions", "info", "episode_<metric>")``, NaN
until the last step.
"""

from __future__ import annotations

from typing import Any

from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from marl_tsc.env import parallel_env
from marl_tsc.wrappers import TensorInfos

GROUP = "junctions"
"""The one agent group of :func:`torchrl_env`."""


def torchrl_env(device: str = "cpu", **kwargs: Any) -> PettingZooWrapper:
    """A TorchRL env of ``marl_tsc.parallel_env(**kwargs)`` (module docstring).

    Args:
        device: torch device of the tensordicts.
        **kwargs: the arguments of :func:`marl_tsc.parallel_env` (``net``, ``demand``, ``seed``,
            env options such as ``horizon`` in seconds); ``action_spaces`` is ``"padded"``.
    """
    env = TensorInfos(parallel_env(**{**kwargs, "action_spaces": "padded"}))
    wrapped = PettingZooWrapper(
        env,
        use_mask=True,
        categorical_actions=True,
        group_map={GROUP: list(env.possible_agents)},
        device=device,
    )
    # The wrapper resets the env to read its specs; end that simulation, so that building a
    # second env (BenchMARL builds a collection and a test env) does not find libsumo taken.
    # The next reset starts a new one.
    env.close()
    return wrapped


def max_decisions(env: PettingZooWrapper) -> int:
    """An upper bound on an episode's decision steps: horizon / delta (a step lasts at least
    ``delta`` seconds), plus one."""
    base = env._env.env
    return base.horizon // base.options.delta + 1
