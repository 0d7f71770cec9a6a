"""marl_tsc: multi-agent reinforcement-learning traffic-signal control on SUMO.

``marl_tsc.parallel_env(net="single", demand="P1", seed=0)`` returns a PettingZoo ParallelEnv
(:class:`marl_tsc.env.TrafficSignalEnv`); ``marl_tsc.gym_env(net="single")`` a Gymnasium env of a
one-junction scenario (:class:`marl_tsc.single_agent.SingleJunctionEnv`). Importing the package
starts nothing and imports no simulator (the two functions import their modules when called).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"
__all__ = ["__version__", "gym_env", "parallel_env"]

if TYPE_CHECKING:
    from marl_tsc.env import TrafficSignalEnv
    from marl_tsc.single_agent import SingleJunctionEnv


def parallel_env(*args: Any, **kwargs: Any) -> TrafficSignalEnv:
    """Create a :class:`marl_tsc.env.TrafficSignalEnv`; see its docstring for arguments."""
    from marl_tsc.env import parallel_env as make

    return make(*args, **kwargs)


def gym_env(**kwargs: Any) -> SingleJunctionEnv:
    """Create a :class:`marl_tsc.single_agent.SingleJunctionEnv`: the Gymnasium single-agent view."""
    from marl_tsc.single_agent import gym_env as make

    return make(**kwargs)
