"""TrafficSignalEnv: a PettingZoo ParallelEnv in which every traffic light is an agent."""

from __future__ import annotations

import numbers
import os
import warnings
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from marl_tsc import scenario as scenarios
from marl_tsc.drawing import NetworkDrawing
from marl_tsc.metrics import DEADLOCK_CHECK_S, EpisodeMetrics, EpisodeStatistics
from marl_tsc.observations import OBSERVATIONS, WithJunctionId
from marl_tsc.rewards import REWARDS
from marl_tsc.signal import (
    NETWORK_PROGRAM,
    PHASE_MODES,
    PhaseLayoutError,
    PhaseMachine,
    all_red_seconds,
    junction_phases,
)
from marl_tsc.sim import BACKENDS, LaneReading, SimConfig, Simulation, libsumo_busy
from marl_tsc.state import NEAR_METRES, AgentLayout, TrafficState
from marl_tsc.topology import read_network

TIMINGS = ("paper", "fixed_step")
"""Values of the env option ``timing`` (:class:`EnvOptions`)."""


ACTION_SPACES = ("own", "padded")
"""How ``TrafficSignalEnv`` declares actions: each agent's own phases, or the padded shared view."""


@dataclass(frozen=True)
class EnvOptions:
    """Options of :class:`TrafficSignalEnv`; defaults are the paper's (Table I, section IV-B).

    Attributes:
        delta: green time span added by each decision, seconds (paper: 10).
        yellow: yellow time shown before a phase change, seconds (paper: 3).
        horizon: episode length in simulated seconds (paper: 1800); None: the scenario's own
            window (``end - begin`` of a ``.sumocfg``), else 1800.
        phases: the action set of each junction (:func:`marl_tsc.signal.junction_phases`):
            ``"auto"`` (the paper's 8 phases on junctions with the paper's layout, the green
            phases of the junction's own program elsewhere), ``"paper"`` or ``"program"``.
        observation: name in :data:`marl_tsc.observations.OBSERVATIONS`.
        reward: name in :data:`marl_tsc.rewards.REWARDS`.
        time_to_teleport: seconds a vehicle may stand before SUMO teleports it; -1 disables
            teleports (the default, so that gridlock stays visible in the metrics).
        sumo_args: extra SUMO command-line arguments.
        sumo_program: when set, SUMO's own signal program of this id (loaded from the network or
            ``additional_files``) runs every light and actions are ignored: how SUMO's fixed-time,
            actuated and delay_based controllers run under the same loop; ``"network"``: each
            light's own program from the network file. None: the env's phases.
        additional_files: SUMO additional files (signal programs, detectors) to load.
        timing: ``"paper"`` (default; the paper's rule, section III-B: a decision extends the
            green by ``delta`` seconds, or shows ``yellow`` seconds of yellow and then the new
            green for ``delta``; agents in lockstep, so one agent's change lengthens everyone's
            step by the yellow) or ``"fixed_step"`` (RESCO's: every agent decides every ``delta``
            seconds; a change shows the yellow, then the red clearance of junctions whose
            program has an all-red phase, inside the step, and the new green for the rest;
            needs ``delta`` > ``yellow`` + all-red).
        upstream: metres upstream of each approach whose lanes the agent also watches (its
            observation's and reward's lanes; 0, the default: the incoming lanes only). The
            walk goes back through junctions without a signal (:func:`marl_tsc.state.upstream_lanes`);
            RESCO's detectors reach 200 m. The metrics keep counting the incoming lanes only.
        junction_id: append a one-hot of the agent's index to its observation
            (:class:`marl_tsc.observations.WithJunctionId`): a junction embedding for the shared
            network. Default False.
        release_rings: break deadlock rings (vehicles each standing behind the next, which
            with teleports off stand to the episode's end, :meth:`marl_tsc.sim.Simulation.waiting_rings`):
            at every ring check (every :data:`marl_tsc.metrics.DEADLOCK_CHECK_S` s, vehicles
            standing longer than that) one vehicle of each ring jumps on along its route
            (:meth:`marl_tsc.sim.Simulation.release_ring`; metric ``released``). Every other
            vehicle still never teleports. A departure from RESCO's protocol; default False.
        min_green: seconds of green an agent shows after changing phase before it may change
            again (0, the default: none). Until then its ``action_mask`` holds only its current
            phase, for every controller alike: the minimum green of field controllers. Time in
            green excludes the yellow and red clearance; a phase the episode started with is
            free. Under ``timing="fixed_step"`` a change shows ``delta - yellow - all-red``
            seconds of green by the next decision, so 5 s binds at RESCO's 5-s / 2-s steps
            (one more step) and never at its 10-s / 3-s steps on junctions without all-red.
        backend: ``"libsumo"`` (in-process, the fast path; one simulation per process),
            ``"traci"`` (SUMO in its own process: several envs in one process, slower), or
            ``"auto"`` (default): libsumo, and TraCI, with a warning, when another env of this
            process holds libsumo. The traffic is the same either way.
    """

    delta: int = 10
    yellow: int = 3
    horizon: int | None = None
    phases: str = "auto"
    observation: str = "queue"
    reward: str = "queue_diff"
    time_to_teleport: float = -1
    sumo_args: tuple[str, ...] = ()
    sumo_program: str | None = None
    additional_files: tuple[str, ...] = ()
    timing: str = "paper"
    upstream: float = 0.0
    junction_id: bool = False
    release_rings: bool = False
    min_green: float = 0.0
    backend: str = "auto"

    def __post_init__(self) -> None:
        for name in ("delta", "yellow", "horizon"):
            value = getattr(self, name)
            if value is None and name == "horizon":
                continue
            if not isinstance(value, numbers.Integral) or isinstance(value, bool):
                raise TypeError(f"option {name!r} must be an int number of seconds, got {value!r}")
        if self.delta < 1 or (self.horizon is not None and self.horizon < 1) or self.yellow < 0:
            raise ValueError(
                f"options need delta >= 1 s, horizon >= 1 s and yellow >= 0 s; got "
                f"delta={self.delta}, horizon={self.horizon}, yellow={self.yellow}"
            )
        if not isinstance(self.time_to_teleport, numbers.Real) or isinstance(self.time_to_teleport, bool):
            raise TypeError(
                f"option 'time_to_teleport' must be a number of seconds, got {self.time_to_teleport!r}"
            )
        if not isinstance(self.sumo_args, (tuple, list)) or not all(
            isinstance(a, str) for a in self.sumo_args
        ):
            raise TypeError(f"option 'sumo_args' must be a tuple of strings, got {self.sumo_args!r}")
        if self.sumo_program is not None and not isinstance(self.sumo_program, str):
            raise TypeError(
                f"option 'sumo_program' must be a program id string or None, got {self.sumo_program!r}"
            )
        if not isinstance(self.additional_files, tuple) or not all(
            isinstance(f, (str, os.PathLike)) for f in self.additional_files
        ):
            raise TypeError(
                f"option 'additional_files' must be a tuple of paths, got {self.additional_files!r}"
            )
        if (
            not isinstance(self.upstream, numbers.Real)
            or isinstance(self.upstream, bool)
            or self.upstream < 0
        ):
            raise ValueError(f"option 'upstream' must be a distance >= 0 m, got {self.upstream!r}")
        green = self.min_green
        if not isinstance(green, numbers.Real) or isinstance(green, bool) or green < 0:
            raise ValueError(f"option 'min_green' must be seconds >= 0, got {self.min_green!r}")
        if not isinstance(self.junction_id, bool):
            raise TypeError(f"option 'junction_id' must be True or False, got {self.junction_id!r}")
        if not isinstance(self.release_rings, bool):
            raise TypeError(f"option 'release_rings' must be True or False, got {self.release_rings!r}")
        if self.timing not in TIMINGS:
            raise ValueError(f"unknown timing {self.timing!r}; expected one of {list(TIMINGS)}")
        if self.timing == "fixed_step" and self.delta <= self.yellow:
            raise ValueError(
                f"timing='fixed_step' shows the yellow inside the step: it needs delta > yellow; got "
                f"delta={self.delta}, yellow={self.yellow}"
            )
        if self.backend not in ("auto", *BACKENDS):
            raise ValueError(f"unknown backend {self.backend!r}; expected 'auto' or one of {list(BACKENDS)}")
        if self.phases not in PHASE_MODES:
            raise ValueError(f"unknown phases {self.phases!r}; expected one of {list(PHASE_MODES)}")
        for name, registry in (("observation", OBSERVATIONS), ("reward", REWARDS)):
            value = getattr(self, name)
            if not isinstance(value, str) or value not in registry:
                raise ValueError(f"unknown {name} {value!r}; expected one of {sorted(registry)}")


OPTION_NAMES = tuple(f.name for f in fields(EnvOptions))
OPTION_DEFAULTS = {f.name: f.default for f in fields(EnvOptions)}
DEFAULT_HORIZON = 1800  # seconds: the paper's episode (section IV-B)


def episode_length(scenario: scenarios.Scenario, options: dict[str, Any]) -> int:
    """Seconds an episode of ``scenario`` lasts under env ``options``: the option ``horizon``,
    else the scenario's own window (a ``.sumocfg``'s ``end - begin``), else 1800."""
    return options.get("horizon") or scenario.duration or DEFAULT_HORIZON


class TrafficSignalEnv(ParallelEnv):
    """Traffic-signal control on a SUMO network; every traffic light is an agent.

    ## Description
    The paper's formulation (Guo et al., ITSC 2019, section III) on any SUMO network with traffic
    lights: every decision step each agent picks one of its junction's green phases. Picking the
    current phase extends it by ``delta`` seconds; picking another first shows ``yellow`` seconds
    of yellow on exactly the links that lose green, then the new phase for ``delta`` seconds.
    SUMO runs in 1-second steps through libsumo.

    Two timings (option ``timing``). ``"paper"`` (the default, the paper's rule): agents act in
    lockstep; a decision step lasts ``delta`` seconds, plus ``yellow`` seconds when at least one
    agent changes phase; an agent that extends keeps its green through that yellow time. With one
    agent (the paper intersection) this is exactly the paper's rule: 10 s when extending, 3 + 10 s
    when changing. ``"fixed_step"`` (RESCO's protocol, and the right one for many agents): every
    step lasts ``delta`` seconds whatever the agents choose; an agent that changes shows its
    yellow, then its program's all-red time if it has one (red on the links that lose green),
    then the new green, all inside the step; one that extends keeps its green for the whole step.

    Agents are the traffic lights with at least two green phases to choose from; a light with a
    single green phase (e.g. a pedestrian crossing) keeps running its own program and is listed
    in ``env.uncontrolled``.

    ## Action Space
    Per agent (argument ``action_spaces``):

    - ``"own"`` (the default, PettingZoo's contract): ``Discrete(n)`` where ``n`` is the number
      of the agent's own phases, so every action inside ``action_space(agent)`` is valid;
      ``infos[agent]["action_mask"]`` (int8, shape (n,)) is all ones (except under option
      ``min_green``, which holds a changed phase alone for its minimum green).
    - ``"padded"`` (the shared view, for one policy over every junction: the shared DQN,
      SuperSuit, TorchRL, BenchMARL, RLlib with a shared policy): ``Discrete(max_actions)`` for
      every agent, where ``max_actions`` is the largest junction's number of phases;
      ``infos[agent]["action_mask"]`` (int8, shape (max_actions,)) is 1 for the agent's own
      phases and 0 for the padding. An action the mask forbids raises ValueError
      (:class:`marl_tsc.wrappers.FoldInvalidActions` folds it onto a valid one instead).

    On a network whose junctions all have the same number of phases the two are the same.
    Action k is phase k in both: :func:`stack_masks` pads "own" masks to the shared width.
    On junctions with the paper's layout (four arms of three lanes, Fig. 1) the action set is
    the paper's 8 phases (Fig. 2), in this order:

    | action | phase        | green movements (right turns move with their through)  |
    |--------|--------------|--------------------------------------------------------|
    | 0      | NS_through   | N and S through + right                                |
    | 1      | EW_through   | E and W through + right                                |
    | 2      | NS_left      | N and S left                                           |
    | 3      | EW_left      | E and W left                                           |
    | 4      | N_all        | N through + right + left                               |
    | 5      | S_all        | S through + right + left                               |
    | 6      | E_all        | E through + right + left                               |
    | 7      | W_all        | W through + right + left                               |

    On any other junction (T-junctions, city junctions) action k is the k-th distinct green
    phase of the junction's own SUMO program (:func:`marl_tsc.signal.program_phases`; yellow and
    all-red phases are dropped, permissive ``g`` greens kept). An action out of range raises
    ValueError naming the agent. The shared DQN uses the padded mask in its argmax, its
    exploration and its bootstrap targets.

    ## Observation Space
    Set by ``observation`` (:mod:`marl_tsc.observations`). Default ``"queue"``:
    ``Box(0, inf, (max_lanes,), float32)``, halting vehicles on each incoming lane, approaches
    clockwise from north, lanes from the rightmost (see
    :class:`marl_tsc.observations.QueueObservation`); 12 lanes on the paper intersection. A
    junction with fewer incoming lanes than the largest (``max_lanes``) is zero-padded at the end,
    so one network can take every agent's observation.

    ## Rewards
    Set by ``reward`` (:mod:`marl_tsc.rewards`). Default ``"queue_diff"``: ``L_t - L_{t+1}``, the
    decrease of the total halting vehicles on the agent's incoming lanes between two decisions.

    ## Starting State
    The network at the scenario's begin time (0, or a ``.sumocfg``'s ``begin``), every agent
    showing its phase 0.

    ## Episode End
    Truncation only, when ``horizon`` simulated seconds have passed (default: the scenario's own
    window, or 1800 s) (the last step is cut short
    to end exactly at the horizon). ``terminations`` are always False: the time limit is not a
    state of the traffic, so learners should bootstrap through it. At the end every agent's info
    holds ``"metrics"``: the metrics of :mod:`marl_tsc.metrics`, and ``"episode"``: Gymnasium's
    ``{"r": the agent's return, "l": decision steps, "t": simulated seconds}`` (reading a metric from
    ``"episode"`` still works, deprecated), and the simulation is closed.

    ## Rendering
    ``render_mode="human"`` runs the same simulation in sumo-gui (through TraCI: libsumo has no
    GUI) and shows it live (slower; the traffic is the same). ``"rgb_array"`` keeps libsumo and
    ``render()`` returns the network at the end of the last step drawn from SUMO's geometry:
    lanes, vehicles and every controlled link's signal, (height, width, 3) uint8, with no
    display or X server (:mod:`marl_tsc.drawing`).

    ## Infos
    Every step, per agent: ``action_mask`` (under option ``min_green``, only the current phase
    while its minimum green runs), ``phase`` (index of the current green; -1 while a
    SUMO program runs the lights), ``time`` (simulation seconds).

    ## Arguments
    - ``net``: ``"single"`` (the paper intersection), a generated name (``"mixed"``,
      ``"arterial5"``, ``"grid3x3"``), or a path to a ``.sumocfg`` or a ``.net.xml``.
    - ``demand``: ``"P1"``..``"P4"`` for named networks (Table III; default P1); leave it None
      for a ``.sumocfg`` (its own routes) or a ``.net.xml`` with ``route_files``.
    - ``seed``: SUMO seed of the first episode; ``reset(seed=s)`` sets it for that episode, and
      ``reset()`` without a seed uses ``seed + number of earlier resets``.
    - ``route_files``: route files for a network given as a path.
    - ``render_mode``: None (default), ``"human"`` or ``"rgb_array"`` (see Rendering).
    - ``action_spaces``: ``"own"`` (default) or ``"padded"`` (see Action Space). Not an env
      option: it changes how actions are declared, never what a phase does, so a model trained
      on either view runs on both.
    - options of :class:`EnvOptions`: ``delta``, ``yellow``, ``horizon``, ``phases``,
      ``observation``, ``reward``, ``time_to_teleport``, ``sumo_args``, ``sumo_program``,
      ``additional_files``, ``timing``, ``upstream``, ``junction_id``, ``release_rings``,
      ``min_green``, ``backend``.

    libsumo holds one simulation per process: at most one env per process can be between reset
    and the end of its episode (a second raises :class:`marl_tsc.sim.SimulationAlreadyRunning`).
    """

    metadata: ClassVar[dict] = {
        "name": "marl_tsc_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        net: str | os.PathLike = "single",
        demand: str | None = None,
        seed: int = 0,
        route_files: list[str | os.PathLike] | None = None,
        render_mode: str | None = None,
        action_spaces: str = "own",
        **options: Any,
    ) -> None:
        if action_spaces not in ACTION_SPACES:
            raise ValueError(f"action_spaces must be one of {list(ACTION_SPACES)}, got {action_spaces!r}")
        unknown = sorted(set(options) - set(OPTION_NAMES))
        if unknown:
            raise TypeError(f"unknown env option(s) {unknown}; expected some of {list(OPTION_NAMES)}")
        if not isinstance(seed, numbers.Integral) or isinstance(seed, bool):
            raise TypeError(f"seed must be an int, got {seed!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unsupported render_mode {render_mode!r}; supported: {self.metadata['render_modes']} or None"
            )
        self.render_mode = render_mode
        self._drawing: NetworkDrawing | None = None  # rgb_array: built at the first render()
        self._view: tuple[np.ndarray, dict[str, str]] | None = None
        for name in ("sumo_args", "additional_files"):
            if isinstance(options.get(name), list):
                options[name] = tuple(options[name])
        self.options = EnvOptions(**options)
        self.scenario = scenarios.resolve(net, demand, route_files)
        self.network = read_network(self.scenario.net_file)
        for routes in self.scenario.route_files:
            scenarios.check_routes(routes, self.network)

        self.horizon = episode_length(self.scenario, {"horizon": self.options.horizon})
        try:
            phases = {
                tls: junction_phases(junction, self.options.phases)
                for tls, junction in self.network.junctions.items()
            }
        except PhaseLayoutError as err:
            raise PhaseLayoutError(f"{self.scenario.net_file}: {err}; try phases='program'") from err
        # a light with fewer than two greens has nothing to choose: it keeps its own program
        self.possible_agents = [tls for tls, p in phases.items() if len(p) >= 2]
        if not self.possible_agents:
            raise ValueError(
                f"{self.scenario.net_file}: no traffic light has two or more green phases to choose from"
            )
        self.uncontrolled = tuple(tls for tls in phases if tls not in self.possible_agents)
        self.phases = {a: phases[a] for a in self.possible_agents}
        self.all_red = {
            a: all_red_seconds(self.network.junctions[a]) if self.options.timing == "fixed_step" else 0
            for a in self.possible_agents
        }
        for agent, red in self.all_red.items():
            if self.options.yellow + red >= self.options.delta:
                raise ValueError(
                    f"{self.scenario.net_file}: traffic light {agent!r} has a {red}-s all-red phase; "
                    f"timing='fixed_step' needs delta > yellow + all-red, got delta={self.options.delta}, "
                    f"yellow={self.options.yellow}"
                )
        self.layout = AgentLayout.build(
            self.network,
            tuple(self.possible_agents),
            [tuple(phase.green for phase in self.phases[a]) for a in self.possible_agents],
            self.options.upstream,
        )
        self._observe = OBSERVATIONS[self.options.observation](self.layout)
        if self.options.junction_id:
            self._observe = WithJunctionId(self._observe)
        self._reward = REWARDS[self.options.reward]
        reads = {*getattr(self._observe, "reads", ()), *getattr(self._reward, "reads", ())}
        self._read_waiting = "waiting" in reads  # one more read per lane, only when used
        self._read_backlog = "backlog" in reads  # one more read per watched edge, only when used
        self._backlog: np.ndarray | None = None
        self._read_near = "near" in reads  # one more read per vehicle on a watched lane, only when used
        self._near: np.ndarray | None = None
        self._near_lanes = np.unique(self.layout.lane_index[self.layout.lane_mask])  # agents' rows only
        observation_space = self._observe.space()
        self.observation_spaces = {a: observation_space for a in self.possible_agents}
        self.action_spaces_view = action_spaces
        widths = {
            a: int(n) if action_spaces == "own" else self.layout.max_actions
            for a, n in zip(self.possible_agents, self.layout.n_actions, strict=True)
        }
        self.action_spaces = {a: spaces.Discrete(widths[a]) for a in self.possible_agents}
        self._masks = {
            a: (np.arange(widths[a]) < n).astype(np.int8)
            for a, n in zip(self.possible_agents, self.layout.n_actions, strict=True)
        }
        self._valid = {a: [bool(v) for v in mask] for a, mask in self._masks.items()}  # for _validate
        self._queue_edges, self._queue_lanes = _queue_groups(self.network, self.layout)
        self.agents: list[str] = []
        self._base_seed = int(seed)
        self._resets = 0
        self.episode_seed: int | None = None
        self._sim: Simulation | None = None
        self._last_sumo_s = 0.0  # the last ended episode's seconds inside SUMO's step
        # the last ended episode's Simulation.trip_totals() at its end (s summed over vehicles, and
        # "vehicles"): what its delay came from, with the departure delay alone; {} before one ends
        self.last_trip_totals: dict[str, float] = {}
        self._machines: dict[str, PhaseMachine] = {}
        self._held: dict[str, int] = {}  # agent -> the phase its minimum green holds
        self._state: TrafficState | None = None
        self._reading: LaneReading | None = None
        self._metrics: EpisodeMetrics | None = None

    # -- PettingZoo API ----------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start a new episode; returns (observations, infos)."""
        del options
        self._close_sim()
        self.episode_seed = int(seed) if seed is not None else self._base_seed + self._resets
        self._resets += 1
        config = SimConfig(
            net_file=self.scenario.net_file,
            route_files=self.scenario.route_files,
            seed=self.episode_seed,
            begin=self.scenario.begin,
            lanes=self.layout.lanes,
            queue_edges=self._queue_edges,
            queue_lanes=self._queue_lanes,
            time_to_teleport=self.options.time_to_teleport,
            extra_args=self.options.sumo_args,
            gui=self.render_mode == "human",
            backend=self._backend(),
            additional_files=(
                *self.scenario.additional_files,
                *(Path(f) for f in self.options.additional_files),
            ),
        )
        self._sim = Simulation(config).start()
        self._machines = {
            a: PhaseMachine(self.phases[a], self.network.junctions[a].n_links) for a in self.possible_agents
        }
        for agent, machine in self._machines.items():
            if self.options.sumo_program is None:
                self._sim.set_signal_state(agent, machine.reset(0))
            elif self.options.sumo_program == NETWORK_PROGRAM:
                self._sim.set_program(agent, self.network.junctions[agent].program_id)
            else:
                self._sim.set_program(agent, self.options.sumo_program)
        self._begin = self._sim.time()
        self._metrics = EpisodeMetrics(n_lanes=self.layout.n_incoming)
        self._next_ring_check = self._begin + DEADLOCK_CHECK_S
        self._returns = dict.fromkeys(self.possible_agents, 0.0)  # per agent, for infos["episode"]
        self._decisions = 0
        self._read_traffic()
        self.agents = list(self.possible_agents)
        self._state = self._snapshot()
        observations = self._observations(self._state)
        self._capture_view()
        return observations, self._infos()

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Apply one action per agent, simulate until the next decision step.

        Returns (observations, rewards, terminations, truncations, infos), dense over agents.
        """
        if self._sim is None or not self.agents:
            raise RuntimeError("step() called without an active episode: call reset() first")
        chosen = self._validate(actions)
        if self.options.sumo_program is not None:
            self._advance(self.options.delta, [False] * len(self.agents))
            return self._finish_step()
        if self.options.timing == "fixed_step":
            self._fixed_step(chosen)
            return self._finish_step()
        machines = [self._machines[a] for a in self.agents]
        yellows = [m.yellow(a) for m, a in zip(machines, chosen, strict=True)]
        in_yellow = [y is not None for y in yellows]
        if any(in_yellow) and self.options.yellow > 0:
            for agent, state in zip(self.agents, yellows, strict=True):
                if state is not None:
                    self._sim.set_signal_state(agent, state)
            self._advance(self.options.yellow, in_yellow)
        for agent, machine, action, switching in zip(self.agents, machines, chosen, in_yellow, strict=True):
            green = machine.switch(action)
            if switching:
                self._sim.set_signal_state(agent, green)
        self._advance(self.options.delta, [False] * len(machines))
        return self._finish_step()

    def _fixed_step(self, chosen: list[int]) -> None:
        """Timing ``"fixed_step"``: ``delta`` seconds for every agent; an agent that changes shows
        its yellow from second 0, its red clearance (all-red junctions) from ``yellow``, and its
        new green from ``yellow + all_red``; one that extends keeps its green throughout."""
        changes: dict[int, list[tuple[str, str]]] = {}  # second of the step -> states to show then
        green_from: dict[str, int] = {}
        for agent, action in zip(self.agents, chosen, strict=True):
            machine = self._machines[agent]
            yellow, clearance = machine.yellow(action), machine.clearance(action)
            if yellow is None:
                green_from[agent] = 0
                continue
            start = self.options.yellow + self.all_red[agent]
            if self.options.yellow > 0:
                changes.setdefault(0, []).append((agent, yellow))
            if self.all_red[agent] > 0:
                changes.setdefault(self.options.yellow, []).append((agent, clearance))
            changes.setdefault(start, []).append((agent, machine.switch(action)))
            green_from[agent] = start
        elapsed = 0
        for second in sorted({*changes, self.options.delta}):
            elapsed += self._simulate(second - elapsed)
            if elapsed < second:  # the horizon cut the step short
                break
            for agent, state in changes.get(second, []):
                self._sim.set_signal_state(agent, state)
        for agent, machine in self._machines.items():
            if agent in green_from:
                machine.tick(float(max(0, elapsed - green_from[agent])))

    def _finish_step(self) -> tuple[dict, dict, dict, dict, dict]:
        self._read_traffic()
        previous, self._state = self._state, self._snapshot()
        observations = self._observations(self._state)
        reward_values = np.asarray(self._reward(previous, self._state), dtype=np.float64).tolist()
        rewards = dict(zip(self.agents, reward_values, strict=True))
        self._decisions += 1
        now = self._reading.time  # read at this decision step, after the last simulated second
        if now >= self._next_ring_check:  # reads only, unless release_rings
            rings = self._sim.waiting_rings(DEADLOCK_CHECK_S)
            self._metrics.add_rings(rings)
            if self.options.release_rings:
                self._metrics.released += sum(self._sim.release_ring(r) is not None for r in rings)
            self._next_ring_check = now + DEADLOCK_CHECK_S
        returns = self._returns
        for agent, reward in rewards.items():
            returns[agent] += reward
        done = now - self._begin >= self.horizon
        terminations = {a: False for a in self.agents}
        truncations = {a: done for a in self.agents}
        infos = self._infos()
        self._capture_view()
        if done:
            self.last_trip_totals = self._sim.trip_totals()
            summary = self._summary(self.last_trip_totals)
            self._last_sumo_s = self._sim.stepping_s
            for agent, info in infos.items():
                info["metrics"] = dict(summary)
                info["episode"] = EpisodeStatistics(
                    self._returns[agent], self._decisions, summary["seconds"], summary
                )
            self._close_sim()
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def close(self) -> None:
        self._close_sim()
        self.agents = []

    def render(self) -> np.ndarray | None:
        """``"human"``: sumo-gui shows the simulation live; returns None. ``"rgb_array"``: the
        network at the end of the last step (or at reset), drawn from SUMO's geometry with its
        vehicles and signal states (:mod:`marl_tsc.drawing`), shape (height, width, 3), uint8;
        no display is needed. None in other modes or before the first reset."""
        if self.render_mode != "rgb_array" or self._view is None:
            return None
        if self._drawing is None:
            self._drawing = NetworkDrawing(self.network)
        return self._drawing.frame(*self._view)

    def _backend(self) -> str:
        """The SUMO client of the next episode (option ``backend``)."""
        if self.options.backend != "auto":
            return self.options.backend
        if libsumo_busy():
            warnings.warn(
                "another env of this process holds libsumo (one simulation per process): this one runs "
                "SUMO through TraCI, slower; pass backend='traci' to choose it, or use separate processes",
                stacklevel=3,
            )
            return "traci"
        return "libsumo"

    def _capture_view(self) -> None:
        """rgb_array: keep what the frame shows (vehicle positions, signal states) before the
        simulation closes; drawing waits for :meth:`render`."""
        if self.render_mode == "rgb_array" and self._sim is not None:
            states = {tls: self._sim.signal_state(tls) for tls in self.network.junctions}
            self._view = (self._sim.vehicle_positions(), states)

    def state(self) -> np.ndarray:
        """Global state for centralised critics: halting vehicles on every watched lane (all
        incoming lanes, then outgoing lanes), shape (len(layout.lanes),), float32."""
        if self._reading is None:
            raise RuntimeError("state() called before reset()")
        return self._reading.halting.astype(np.float32)

    @property
    def metrics(self) -> dict[str, float]:
        """Metrics of the episode so far (time loss over vehicles arrived so far)."""
        if self._metrics is None:
            raise RuntimeError("metrics read before reset()")
        if self._sim is None:
            return self._metrics.summary(float("nan"))
        return self._summary()

    def _summary(self, totals: dict[str, float] | None = None) -> dict[str, float]:
        """The metrics now, from ``totals`` (:meth:`Simulation.trip_totals`; read when None)."""
        if totals is None:
            totals = self._sim.trip_totals()
        per_vehicle = {
            k: totals[k] / max(1, totals["vehicles"]) for k in ("delay", "travel_time", "waiting_time")
        }
        return self._metrics.summary(self._sim.trip_statistics()["time_loss"], **per_vehicle)

    @property
    def sumo_seconds(self) -> float:
        """Wall seconds (a profile, not a metric) the current episode, or the last one once it
        ended, spent inside SUMO's step; 0 before the first reset."""
        return self._sim.stepping_s if self._sim is not None else self._last_sumo_s

    @property
    def reading(self) -> LaneReading:
        """The simulator's last per-second read: halting and vehicles on every watched lane, in
        ``layout.lanes`` order (incoming lanes first, then outgoing lanes)."""
        if self._reading is None:
            raise RuntimeError("no reading before reset()")
        return self._reading

    @property
    def simulation(self) -> Simulation:
        """The live simulation (for controllers that run SUMO's own programs, and for tests)."""
        if self._sim is None:
            raise RuntimeError("no live simulation: call reset() first")
        return self._sim

    # -- internals ---------------------------------------------------------------------------
    def _validate(self, actions: dict[str, Any]) -> list[int]:
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> int, got {type(actions).__name__}")
        if len(actions) != len(self.agents) or not all(a in actions for a in self.agents):
            missing = [a for a in self.agents if a not in actions]
            if missing:
                raise ValueError(f"missing actions for agents {missing}; every agent acts every step")
            extra = sorted(set(actions) - set(self.agents))
            raise ValueError(f"actions for unknown agents {extra}; agents are {self.agents}")
        chosen = []
        held = self._held
        for agent in self.agents:
            value = actions[agent]
            valid = self._valid[agent]
            plain = type(value) is int and 0 <= value < len(valid) and valid[value]
            if plain and held.get(agent, value) == value:
                chosen.append(value)  # the common case: a valid plain int
                continue
            if isinstance(value, np.ndarray) and value.shape == ():
                value = value.item()
            if type(value) is not int and (
                not isinstance(value, numbers.Integral) or isinstance(value, bool)
            ):
                raise ValueError(f"action for agent {agent!r} must be an int, got {value!r}")
            if not (0 <= value < self.action_spaces[agent].n) or not self._masks[agent][value]:
                valid = np.flatnonzero(self._masks[agent]).tolist()
                raise ValueError(f"action {value} for agent {agent!r} is outside its action space {valid}")
            if held.get(agent, value) != value:
                raise ValueError(
                    f"action {value} for agent {agent!r}: its phase {held[agent]} has shown less than "
                    f"min_green={self.options.min_green} s of green, so its action_mask allows "
                    f"only {held[agent]}"
                )
            chosen.append(int(value))
        return chosen

    def _simulate(self, seconds: int) -> int:
        """Simulate up to ``seconds`` (never past the horizon), counting metrics every second;
        returns the seconds simulated."""
        end = self._begin + self.horizon
        steps = max(0, min(seconds, round(end - self._sim.time())))
        self._metrics.add(self._sim.advance(steps))
        return steps

    def _advance(self, seconds: int, in_yellow: list[bool]) -> None:
        """Simulate up to ``seconds`` (never past the horizon); green time counts for the agents
        not in yellow."""
        steps = self._simulate(seconds)
        for machine, yellow in zip(self._machines.values(), in_yellow, strict=True):
            if not yellow:
                machine.tick(float(steps))

    def _read_traffic(self) -> None:
        """Read the traffic at a decision step: every watched lane (and their waiting times when
        used), the insertion backlog on the agents' edges and the vehicles near each lane's end
        when used."""
        self._reading = self._sim.read_lanes(self._read_waiting)
        self._backlog = self._sim.read_backlog(self.layout.edges) if self._read_backlog else None
        self._near = self._sim.vehicles_near_end(NEAR_METRES, self._near_lanes) if self._read_near else None

    def _snapshot(self) -> TrafficState:
        machines = self._machines.values()
        reading = self._reading
        backlog = None if self._backlog is None else self.layout.edge_rows @ self._backlog.astype(np.float32)
        optional = [values for values in (reading.waiting, self._near) if values is not None]
        rows, outgoing = self.layout.gather_stack(reading.halting, reading.vehicles, *optional)
        extra = iter(rows[2:])
        return TrafficState(
            time=reading.time,
            halting=rows[0],
            vehicles=rows[1],
            phase=np.fromiter((m.current for m in machines), dtype=np.int64, count=len(machines)),
            time_in_phase=np.fromiter(
                (m.time_in_phase for m in machines), dtype=np.float32, count=len(machines)
            ),
            waiting=None if reading.waiting is None else next(extra),
            outgoing_halting=outgoing,
            backlog=backlog,
            near=None if self._near is None else next(extra),
        )

    def _observations(self, state: TrafficState) -> dict[str, np.ndarray]:
        batch = self._observe(state)
        return dict(zip(self.agents, batch, strict=True))  # every agent acts until the episode ends

    def _infos(self) -> dict[str, dict]:
        time = self._reading.time if self._reading is not None else 0.0
        self._held = self._in_min_green()
        infos = {
            a: {"action_mask": self._masks[a].copy(), "phase": phase, "time": time}
            for a, phase in zip(self.agents, self._phases_shown(), strict=True)
        }
        for agent, phase in self._held.items():
            mask = infos[agent]["action_mask"]
            mask[:] = 0
            mask[phase] = 1
        return infos

    def _in_min_green(self) -> dict[str, int]:
        """Agent -> its current phase, for the agents whose minimum green (option ``min_green``)
        still runs: they changed phase and have shown less than ``min_green`` s of it since."""
        if self.options.min_green <= 0 or self.options.sumo_program is not None:
            return {}
        return {
            a: m.current
            for a in self.agents
            if (m := self._machines[a]).changed and m.time_in_phase < self.options.min_green
        }

    def _phases_shown(self) -> list[int]:
        if self.options.sumo_program is not None:
            return [-1] * len(self.agents)
        return [self._machines[a].current for a in self.agents]

    def _close_sim(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None

    def __del__(self) -> None:
        # never raise from a finaliser (module globals may already be gone at interpreter exit)
        try:  # noqa: SIM105 - contextlib may be torn down already
            self._close_sim()
        except Exception:
            pass


def _queue_groups(network: Any, layout: AgentLayout) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Split the incoming lanes into whole edges (summed per edge by SUMO: one read per edge and
    second) and the remaining single lanes of edges that are only partly incoming."""
    incoming = set(layout.lanes[: layout.n_incoming])
    edges, singles = [], []
    for edge in dict.fromkeys(network.lanes[lane].edge for lane in layout.lanes[: layout.n_incoming]):
        lanes = [lane.id for lane in network.lanes_of_edge[edge]]
        if all(lane in incoming for lane in lanes):
            edges.append(edge)
        else:
            singles += [lane for lane in lanes if lane in incoming]
    return tuple(edges), tuple(singles)


def stack_masks(infos: dict[str, dict], agents: list[str], width: int) -> np.ndarray:
    """The agents' action masks as one (len(agents), width) int8 array, each zero-padded to
    ``width`` (the shared view's ``max_actions``): the same array under either ``action_spaces``."""
    masks = np.zeros((len(agents), width), dtype=np.int8)
    for i, agent in enumerate(agents):
        mask = infos[agent]["action_mask"]
        masks[i, : len(mask)] = mask
    return masks


def parallel_env(
    net: str | os.PathLike = "single", demand: str | None = None, seed: int = 0, **options: Any
) -> TrafficSignalEnv:
    """Create the environment: ``marl_tsc.parallel_env(net="single", demand="P1", seed=0)``.

    See :class:`TrafficSignalEnv` for the arguments and options (``action_spaces="padded"``: one
    action space shared by every agent, with masks).
    """
    return TrafficSignalEnv(net=net, demand=demand, seed=seed, **options)
