"""The learned controller: a trained Q-network acting greedily (masked argmax), all agents in one
forward pass. Usable as a plain policy in any loop: ``DQNController(checkpoint).act(obs, infos)``.

A checkpoint knows the env it was trained in (:data:`marl_tsc.learner.MODEL_OPTIONS`):
:meth:`DQNController.env_options` asks for exactly those options, so the model is evaluated at
its own decision interval and on its own observation, and refuses options that contradict them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from marl_tsc.controllers.base import Controller, ControllerError
from marl_tsc.dqn import q_rows, select_actions
from marl_tsc.env import stack_masks
from marl_tsc.files import file_digest
from marl_tsc.learner import load_checkpoint, model_identity, q_network, trained_env_options, trained_run
from marl_tsc.scenario import Scenario
from marl_tsc.topology import Network


class DQNController(Controller):
    """Greedy policy of a checkpoint written by :func:`marl_tsc.training.train`.

    Args:
        checkpoint: path of the ``.pt`` checkpoint (one model, or a snapshot ensemble acting on
            the mean of its members' Q-values: :func:`marl_tsc.learner.save_checkpoint` with ``ensemble``).
        epsilon: exploration rate while evaluating (0: greedy, the default).
        force: run on a network other than the one the model was trained on (a generalisation
            study); without it, that is a :class:`ControllerError`.
        max_green: seconds; an agent whose phase has been its current one this long (counted
            from the first decision that saw it current) must change at this decision, to the
            best other valid phase: a maximum green, as signal controllers in the field have.
            None (the default): the model decides alone.
    """

    name = "dqn"

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        epsilon: float = 0.0,
        force: bool = False,
        max_green: float | None = None,
    ) -> None:
        if checkpoint is None:
            raise ControllerError(
                "controller 'dqn' needs a checkpoint (e.g. --set dqn.checkpoint='\"m.pt\"')"
            )
        torch.set_num_threads(1)  # one small forward pass per decision: threads only add overhead
        state = load_checkpoint(Path(checkpoint))
        shape, config = state["shape"], state["config"]
        self.checkpoint = Path(checkpoint)
        self.obs_scale = float(config.get("obs_scale", 1.0))
        self.obs_dim, self.n_actions = shape["obs_dim"], shape["n_actions"]
        self.n_agents = shape["n_agents"] if config.get("independent", False) else None  # per-agent nets
        self.q = q_network(state)  # one Q-network, or a snapshot ensemble's mean
        self.epsilon = epsilon
        self.trained_options = trained_env_options(state)
        self.model_id = model_identity(state)  # what evaluation rows are keyed by
        self.trained_on = state.get("extra", {}).get("identity", {}).get("network")  # net file digest
        self.trained_net = trained_run(state).get("net")
        self.force = bool(force)
        if max_green is not None and (isinstance(max_green, bool) or not max_green > 0):
            raise ControllerError(f"dqn: max_green must be a time > 0 s or None, got {max_green!r}")
        self.max_green = max_green

    @classmethod
    def from_network(cls, q: torch.nn.Module, obs_scale: float = 1.0, epsilon: float = 0.0) -> DQNController:
        """The greedy policy of an in-memory Q-network (e.g. during training, for validation);
        ``q`` maps (n, obs_dim) to (n, n_actions) and is used as it is, not copied."""
        linears = [m for m in q.modules() if isinstance(m, torch.nn.Linear)]
        controller = cls.__new__(cls)
        controller.checkpoint = Path("<in memory>")
        controller.obs_scale = float(obs_scale)
        controller.obs_dim = q.obs_dim if hasattr(q, "obs_dim") else linears[0].in_features
        controller.n_actions = q.n_actions if hasattr(q, "n_actions") else linears[-1].out_features
        controller.n_agents = getattr(q, "n_agents", None)
        controller.q, controller.epsilon = q, epsilon
        controller.trained_options, controller.trained_on, controller.force = {}, None, False
        controller.model_id, controller.max_green = "", None
        return controller

    def env_options(self, scenario: Scenario, network: Network, options: dict[str, Any]) -> dict[str, Any]:
        """The options the model was trained with; ControllerError when ``options`` gives
        another value for one of them."""
        del scenario, network
        clash = {
            k: (options[k], v) for k, v in self.trained_options.items() if k in options and options[k] != v
        }
        if clash:
            said = ", ".join(
                f"{k}={given!r} (trained with {k}={trained!r})" for k, (given, trained) in clash.items()
            )
            raise ControllerError(
                f"checkpoint {self.checkpoint} cannot run with {said}: drop those options (the model "
                "brings its own) or evaluate a model trained with them"
            )
        return dict(self.trained_options)

    def check(self, env: Any) -> None:
        """ControllerError when the env's network is not the model's (unless ``force``) or its
        observations and actions have another size."""
        if self.trained_on and not self.force and file_digest(env.network.path) != self.trained_on:
            raise ControllerError(
                f"checkpoint {self.checkpoint} was trained on {self.trained_net}; this env runs "
                f"{env.network.path}, another network: evaluate it there with force=True "
                "(evaluate --force), as a generalisation study"
            )
        agent = env.possible_agents[0]
        obs_dim = env.observation_space(agent).shape[0]
        n_actions = env.layout.max_actions  # the shared view's width, under either action_spaces
        if (obs_dim, n_actions) != (self.obs_dim, self.n_actions):
            raise ControllerError(
                f"checkpoint {self.checkpoint} expects observations of {self.obs_dim} values and "
                f"{self.n_actions} actions; this env has {obs_dim} and {n_actions}"
            )
        if self.n_agents is not None and len(env.possible_agents) != self.n_agents:
            raise ControllerError(
                f"checkpoint {self.checkpoint} holds one network per agent for {self.n_agents} "
                f"agents; this env has {len(env.possible_agents)}"
            )

    def reset(self, env: Any, seed: int) -> None:
        super().reset(env, seed)
        self._green_since: dict[str, tuple[int, float]] = {}  # agent -> (phase, since when, s)

    def act(self, observations: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, int]:
        agents = list(observations)
        if self.n_agents is not None:  # one network per agent: rows in the env's agent order
            agents = [a for a in self.env.possible_agents if a in observations]
            if len(agents) != self.n_agents:
                raise ControllerError(
                    f"checkpoint {self.checkpoint} has one network per agent and needs all "
                    f"{self.n_agents} agents' observations; got {len(agents)}"
                )
        obs = np.stack([observations[a] for a in agents]).astype(np.float32)
        mask = stack_masks(infos, agents, self.n_actions)
        if self.max_green is not None:
            mask = self._end_long_greens(agents, infos, mask)
        actions = select_actions(self.q, obs, mask, self.epsilon, self.rng, self.obs_scale)
        return {a: int(actions[i]) for i, a in enumerate(agents)}

    def _end_long_greens(self, agents: list[str], infos: dict[str, dict], mask: np.ndarray) -> np.ndarray:
        """``mask`` without each agent's current phase where that green has lasted
        ``max_green`` s and another phase is valid."""
        mask = mask.copy()
        for i, agent in enumerate(agents):
            phase, now = int(infos[agent]["phase"]), float(infos[agent]["time"])
            shown, since = self._green_since.get(agent, (phase, now))
            since = since if shown == phase else now
            self._green_since[agent] = (phase, since)
            if now - since >= self.max_green and mask[i].sum() > 1:
                mask[i, phase] = 0
        return mask

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values for a batch of observations (n, obs_dim) -> (n, n_actions) (a per-agent
        model: rows in the env's agent order)."""
        with torch.no_grad():
            return q_rows(self.q, torch.as_tensor(obs * self.obs_scale, dtype=torch.float32)).numpy()
