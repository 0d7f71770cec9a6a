"""marl_tsc: multi-agent reinforcement-learning traffic-signal control on SUMO.

``marl_tsc.parallel_env(net="single", demand="P1", seed=0)`` returns a PettingZoo ParallelEnv
(:class:`marl_tsc.env.TrafficSignalEnv`). Importing the package starts nothing and imports no
simulator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["__version__", "parallel_env"]

if TYPE_CHECKING:
    from marl_tsc.env import TrafficSignalEnv


def parallel_env(*args: Any, **kwargs: Any) -> TrafficSignalEnv:
    """Create a :class:`marl_tsc.env.TrafficSignalEnv`; see its docstring for arguments."""
    from marl_tsc.env import parallel_env as make

    return make(*args, **kwargs)
