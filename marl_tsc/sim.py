"""The simulator layer: the only module of marl_tsc that imports libsumo (and TraCI).

One :class:`Simulation` wraps one libsumo simulation. libsumo holds a single simulation per process
and silently replaces a running one when started again, so :meth:`Simulation.start` refuses to start
while any simulation is live in this process (:class:`SimulationAlreadyRunning`). Parallel
simulations are separate processes, never threads.

Every simulated second is read once: the halting vehicles per incoming edge (one value per
edge; through subscriptions over TraCI) and the simulation's counts (a subscription):
:meth:`Simulation.advance` steps a run of seconds and sums them in one loop (what the env
uses), :meth:`Simulation.step` returns one second's; per-lane arrays are read only at decision
steps (:meth:`Simulation.read_lanes`), in a fixed lane order.
Nothing happens at import time: libsumo is imported, and SUMO_HOME resolved, on the first start.

``SimConfig.gui=True`` runs the same simulation in sumo-gui through TraCI instead (libsumo has no
GUI): the same commands, reads and results, slower; for watching and recording.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

# libsumo variable ids (libsumo.constants); fixed by the TraCI protocol.
LAST_STEP_VEHICLE_HALTING_NUMBER = 0x14
VAR_DEPARTED_VEHICLES_NUMBER = 0x73
VAR_TELEPORT_STARTING_VEHICLES_NUMBER = 0x75
VAR_ARRIVED_VEHICLES_NUMBER = 0x79
VAR_COLLIDING_VEHICLES_NUMBER = 0x80
VAR_LOADED_VEHICLES_NUMBER = 0x71
MOVE_TELEPORT = 1  # vehicle.moveTo's reason: a teleport (libsumo.constants.MOVE_TELEPORT)

_HALTING = itemgetter(LAST_STEP_VEHICLE_HALTING_NUMBER)  # a subscription result's halting count

SIMULATION_VARIABLES = (
    VAR_LOADED_VEHICLES_NUMBER,
    VAR_DEPARTED_VEHICLES_NUMBER,
    VAR_ARRIVED_VEHICLES_NUMBER,
    VAR_TELEPORT_STARTING_VEHICLES_NUMBER,
    VAR_COLLIDING_VEHICLES_NUMBER,
)


class SimulationError(RuntimeError):
    """SUMO refused to start or failed while running; the message says why."""


class SimulationAlreadyRunning(SimulationError):
    """A libsumo simulation is already live in this process."""


def sumo_home() -> Path:
    """SUMO_HOME from the environment, else the folder of the installed ``eclipse-sumo`` wheel.

    Sets ``os.environ["SUMO_HOME"]`` when it was unset, as SUMO's tools expect it.
    """
    if not os.environ.get("SUMO_HOME"):
        try:
            import sumo  # the eclipse-sumo wheel
        except ImportError as err:
            raise SimulationError("SUMO not found: set SUMO_HOME or install the eclipse-sumo wheel") from err
        os.environ["SUMO_HOME"] = str(sumo.SUMO_HOME)
    return Path(os.environ["SUMO_HOME"])


def load_libsumo() -> ModuleType:
    """Import libsumo (resolving SUMO_HOME) without starting a simulation: a process that forks
    children to simulate imports it once instead of in every child (:mod:`marl_tsc.isolation`)."""
    sumo_home()
    import libsumo

    return libsumo


def _traci() -> ModuleType:
    sumo_home()
    import traci

    return traci


def gui_binary() -> Path:
    """The sumo-gui executable (SUMO_HOME/bin, the eclipse-sumo wheel, or PATH); SimulationError
    saying what to install when there is none, or no display to show it on."""
    candidates = [sumo_home() / "bin" / "sumo-gui"]
    try:
        import sumo  # the eclipse-sumo wheel

        candidates.append(Path(sumo.SUMO_HOME) / "bin" / "sumo-gui")
    except ImportError:
        pass
    found = next((c for c in candidates if c.exists()), None) or shutil.which("sumo-gui")
    if found is None:
        raise SimulationError(
            "sumo-gui not found: install the eclipse-sumo wheel (it ships sumo-gui) or SUMO itself"
        )
    if not os.environ.get("DISPLAY"):
        raise SimulationError(
            "sumo-gui needs a display: set DISPLAY, or run headless under `xvfb-run -a ...` "
            "(Debian/Ubuntu: apt-get install xvfb); render_mode='rgb_array' draws frames with no display"
        )
    return Path(found)


_live: Simulation | None = None
_libsumo_starts = 0
BACKENDS = ("libsumo", "traci")


def libsumo_busy() -> bool:
    """Whether a libsumo simulation is live in this process (a second one must use TraCI)."""
    return _live is not None


def libsumo_starts() -> int:
    """How many libsumo simulations this process has started. After the first, a simulation may
    not repeat what a fresh process gives for the same seed (:mod:`marl_tsc.isolation`)."""
    return _libsumo_starts


@dataclass(frozen=True)
class StepCounts:
    """What one simulated second produced: the totals the episode metrics need.

    Attributes:
        time: simulation time after the step, in seconds.
        queue: halting vehicles (speed <= 0.1 m/s) summed over the queue lanes
            (``SimConfig.queue_edges`` and ``queue_lanes``).
        loaded: vehicles loaded (scheduled to depart) during the step.
        departed: vehicles inserted into the network during the step.
        arrived: vehicles that reached their destination during the step.
        teleports: vehicles that started a teleport during the step.
        collisions: vehicles involved in a collision during the step.
    """

    time: float
    queue: int
    loaded: int
    departed: int
    arrived: int
    teleports: int
    collisions: int


@dataclass
class StepTotals:
    """What a run of one-second steps produced, summed (:meth:`Simulation.advance`).

    Attributes:
        seconds: one-second steps simulated.
        halting_vehicle_seconds: :attr:`StepCounts.queue` summed over the steps (vehicle-seconds).
        last_queue: :attr:`StepCounts.queue` of the last step (vehicles; 0 when none ran).
        departed, arrived, teleports, collisions: :class:`StepCounts`' vehicles, summed.
    """

    seconds: int = 0
    halting_vehicle_seconds: int = 0
    last_queue: int = 0
    departed: int = 0
    arrived: int = 0
    teleports: int = 0
    collisions: int = 0

    def merge(self, other: StepTotals) -> None:
        """Add the seconds of ``other``, which follow these."""
        self.seconds += other.seconds
        self.halting_vehicle_seconds += other.halting_vehicle_seconds
        self.departed += other.departed
        self.arrived += other.arrived
        self.teleports += other.teleports
        self.collisions += other.collisions
        if other.seconds:
            self.last_queue = other.last_queue

    @classmethod
    def of_second(cls, counts: StepCounts) -> StepTotals:
        """The totals of one second's :class:`StepCounts`."""
        return cls(
            1,
            counts.queue,
            counts.queue,
            counts.departed,
            counts.arrived,
            counts.teleports,
            counts.collisions,
        )


@dataclass(frozen=True)
class LaneReading:
    """Per-lane state at a decision step, lanes in ``SimConfig.lanes`` order.

    Attributes:
        time: simulation time in seconds.
        halting: halting vehicles (speed <= 0.1 m/s) per lane, shape (n_lanes,), int64.
        vehicles: vehicles per lane, shape (n_lanes,), int64.
        waiting: seconds the vehicles on each lane have been waiting (SUMO's lane waiting
            time: the sum over its vehicles of the time since each last moved), shape
            (n_lanes,), float64; None unless asked for (one more read per lane).
    """

    time: float
    halting: np.ndarray
    vehicles: np.ndarray
    waiting: np.ndarray | None = None


@dataclass(frozen=True)
class SimConfig:
    """How to start SUMO.

    Attributes:
        net_file: the ``.net.xml``.
        route_files: ``.rou.xml`` files.
        seed: SUMO's ``--seed``: fixes every random draw of the simulation, arrivals included.
        lanes: lane ids read at decision steps, in the order of :class:`LaneReading` arrays.
        queue_edges: edges whose halting vehicles are summed every second (all their lanes count).
        queue_lanes: further single lanes summed every second. Summing per edge where it can is
            what keeps the per-second read cheap: one value per edge instead of per lane.
        begin: simulation start time in seconds.
        time_to_teleport: seconds a vehicle may stand before SUMO teleports it; -1 never.
        additional_files: ``.add.xml`` files (detectors, signal programs).
        extra_args: further SUMO command-line arguments, passed unchanged.
        gui: run in sumo-gui through TraCI (same simulation, for watching) instead of libsumo.
        backend: ``"libsumo"`` (in-process, fast; one simulation per process) or ``"traci"``
            (SUMO in its own process over a socket: several simulations per process, slower).
        window: sumo-gui window size in pixels (width, height).
    """

    net_file: Path
    route_files: tuple[Path, ...]
    seed: int
    lanes: tuple[str, ...]
    queue_edges: tuple[str, ...] = ()
    queue_lanes: tuple[str, ...] = ()
    begin: float = 0.0
    time_to_teleport: float = -1
    additional_files: tuple[Path, ...] = ()
    extra_args: tuple[str, ...] = field(default=())
    gui: bool = False
    backend: str = "libsumo"
    window: tuple[int, int] = (800, 600)

    def command(self) -> list[str]:
        cmd = [
            "sumo",
            "--net-file", str(self.net_file),
            "--route-files", ",".join(str(p) for p in self.route_files),
            "--seed", str(int(self.seed)),
            "--begin", f"{self.begin:g}",
            "--step-length", "1",
            "--time-to-teleport", f"{self.time_to_teleport:g}",
            "--device.tripinfo.probability", "1",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip
        if self.additional_files:
            cmd += ["--additional-files", ",".join(str(p) for p in self.additional_files)]
        return cmd + list(self.extra_args)


@dataclass(frozen=True)
class _Calls:
    """The simulator calls of the hot loops, bound once per start.

    On libsumo they are the compiled functions themselves: libsumo's Python wrappers add a frame
    per call (``simulationStep`` also runs libsumo's step listeners, which marl_tsc never adds),
    about a third of a lane read's cost; the queue is read edge by edge, which costs less than
    a subscription's dict per edge and second and spares SUMO evaluating the subscriptions in
    its step. Over TraCI every call is a round trip, so the queue comes from subscriptions
    (one message per second).
    """

    step: Any
    queue: Any  # () -> halting vehicles on the queue edges and lanes now
    simulation_results: Any
    lane_halting: Any
    lane_vehicles: Any
    lane_waiting: Any
    subscribe_queue: bool

    @classmethod
    def of(cls, module: ModuleType, api: Any, over_traci: bool, config: SimConfig) -> _Calls:
        compiled = None if over_traci else getattr(module, "_libsumo", None)
        edges, lanes = config.queue_edges, config.queue_lanes
        if compiled is None or not hasattr(compiled, "edge_getLastStepHaltingNumber"):
            lane = api.lane
            edge_results, lane_results = api.edge.getAllSubscriptionResults, lane.getAllSubscriptionResults

            def subscribed_queue() -> int:
                queue = sum(map(_HALTING, edge_results().values())) if edges else 0
                return queue + sum(map(_HALTING, lane_results().values())) if lanes else queue

            return cls(
                api.simulationStep,
                subscribed_queue,
                api.simulation.getSubscriptionResults,
                lane.getLastStepHaltingNumber,
                lane.getLastStepVehicleNumber,
                lane.getWaitingTime,
                True,
            )
        edge_halting = compiled.edge_getLastStepHaltingNumber
        lane_halting = compiled.lane_getLastStepHaltingNumber

        def read_queue() -> int:
            queue = sum(map(edge_halting, edges))
            return queue + sum(map(lane_halting, lanes)) if lanes else queue

        return cls(
            compiled.simulation_step,
            read_queue,
            compiled.simulation_getSubscriptionResults,
            lane_halting,
            compiled.lane_getLastStepVehicleNumber,
            compiled.lane_getWaitingTime,
            False,
        )


class Simulation:
    """One live SUMO simulation, through libsumo (default) or TraCI; use as a context manager so
    it is always closed.

    Args:
        config: files, seed and the lanes to read every step.
    """

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self._sumo: Any = None  # the libsumo module, or a TraCI connection
        self._errors: tuple[type[BaseException], ...] = (RuntimeError,)
        self.stepping_s = 0.0  # wall seconds inside SUMO's simulationStep since start() (profiling)
        self.releases: list[dict[str, Any]] = []  # the moves of release_ring since start()
        self._fast: _Calls | None = None  # the calls of the per-second and per-decision loops

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> Simulation:
        global _live, _libsumo_starts
        if self.config.backend not in BACKENDS:
            raise SimulationError(
                f"unknown SUMO backend {self.config.backend!r}; expected one of {list(BACKENDS)}"
            )
        over_traci = self.config.gui or self.config.backend == "traci"
        module = _traci() if over_traci else load_libsumo()
        if not over_traci and (libsumo_busy() or module.simulation.isLoaded()):
            raise SimulationAlreadyRunning(
                "a libsumo simulation is already running in this process; close it first "
                "(libsumo holds one simulation per process: use separate processes for parallel runs, "
                "or backend='traci')"
            )
        for path in (self.config.net_file, *self.config.route_files, *self.config.additional_files):
            if not Path(path).is_file():
                raise FileNotFoundError(f"SUMO input file not found: {path}")
        command = self.config.command()
        if over_traci and not self.config.gui:
            command = [str(sumo_home() / "bin" / "sumo"), *command[1:]]  # TraCI starts the binary
        if self.config.gui:
            width, height = self.config.window
            command = [str(gui_binary()), *command[1:], "--start", "--quit-on-end"]
            command += ["--window-size", f"{width},{height}", "--delay", "0"]
        self._errors = (module.TraCIException, getattr(module, "FatalTraCIError", RuntimeError))
        label = f"marl_tsc-{os.getpid()}-{id(self)}"
        try:
            if over_traci:
                module.start(command, label=label)
            else:
                _libsumo_starts += 1
                module.start(command)
        except self._errors as err:
            raise SimulationError(f"SUMO could not start with {' '.join(command)}: {err}") from err
        api = module.getConnection(label) if over_traci else module
        self.stepping_s, self.releases = 0.0, []
        if not over_traci:
            _live = self
        self._sumo = api
        self._fast = _Calls.of(module, api, over_traci, self.config)
        try:
            for edge in self.config.queue_edges:
                if self._fast.subscribe_queue:
                    api.edge.subscribe(edge, (LAST_STEP_VEHICLE_HALTING_NUMBER,))
                else:
                    api.edge.getLastStepHaltingNumber(edge)  # an unknown id fails here, not mid-run
            for lane in self.config.queue_lanes:
                if self._fast.subscribe_queue:
                    api.lane.subscribe(lane, (LAST_STEP_VEHICLE_HALTING_NUMBER,))
                else:
                    api.lane.getLastStepHaltingNumber(lane)
            api.simulation.subscribe(SIMULATION_VARIABLES)
        except self._errors as err:
            self.close()
            raise SimulationError(f"could not subscribe to the network's lanes: {err}") from err
        return self

    def close(self) -> None:
        """Close the simulation (idempotent)."""
        global _live
        if self._sumo is not None:
            try:
                self._sumo.close()
            except self._errors[1:] as err:  # sumo-gui (or the TraCI server) already closed
                del err
            finally:
                self._sumo = None
                self._fast = None
                if _live is self:
                    _live = None

    def __enter__(self) -> Simulation:
        return self.start() if self._sumo is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self._sumo is not None

    def _api(self) -> Any:
        if self._sumo is None:
            raise SimulationError("the simulation is not running: call start() first")
        return self._sumo

    # -- stepping and reading ----------------------------------------------------------------
    def step(self) -> StepCounts:
        """Advance one second; return the per-second totals (from subscriptions)."""
        sumo = self._api()
        started = time.perf_counter()
        try:
            sumo.simulationStep()
        except self._errors as err:
            raise self._step_failed(err) from err
        self.stepping_s += time.perf_counter() - started
        return self.counts()

    def _step_failed(self, err: BaseException) -> SimulationError:
        hint = " (sumo-gui closed?)" if self.config.gui else ""
        return SimulationError(f"SUMO failed during a step{hint}: {err}")

    def advance(self, seconds: int) -> StepTotals:
        """Advance ``seconds`` one-second steps; return their per-second totals, summed (the
        same numbers as :meth:`step` every second, without a Python object per second)."""
        self._api()
        calls = self._fast
        run_step, clock = calls.step, time.perf_counter
        read_queue = calls.queue
        simulation = calls.simulation_results
        queue_sum = departed = arrived = teleports = collisions = queue = 0
        stepping = 0.0
        for _ in range(seconds):
            started = clock()
            try:
                run_step()
            except self._errors as err:
                raise self._step_failed(err) from err
            stepping += clock() - started
            queue = read_queue()
            queue_sum += queue
            sim = simulation()
            departed += sim[VAR_DEPARTED_VEHICLES_NUMBER]
            arrived += sim[VAR_ARRIVED_VEHICLES_NUMBER]
            teleports += sim[VAR_TELEPORT_STARTING_VEHICLES_NUMBER]
            collisions += sim[VAR_COLLIDING_VEHICLES_NUMBER]
        self.stepping_s += stepping
        return StepTotals(
            seconds=seconds,
            halting_vehicle_seconds=int(queue_sum),
            last_queue=int(queue),
            departed=int(departed),
            arrived=int(arrived),
            teleports=int(teleports),
            collisions=int(collisions),
        )

    def counts(self) -> StepCounts:
        """The per-second totals of the last step."""
        sumo = self._api()
        queue = self._fast.queue()
        sim = sumo.simulation.getSubscriptionResults()
        return StepCounts(
            time=float(sumo.simulation.getTime()),
            queue=int(queue),
            loaded=int(sim.get(VAR_LOADED_VEHICLES_NUMBER, 0)),
            departed=int(sim.get(VAR_DEPARTED_VEHICLES_NUMBER, 0)),
            arrived=int(sim.get(VAR_ARRIVED_VEHICLES_NUMBER, 0)),
            teleports=int(sim.get(VAR_TELEPORT_STARTING_VEHICLES_NUMBER, 0)),
            collisions=int(sim.get(VAR_COLLIDING_VEHICLES_NUMBER, 0)),
        )

    def read_lanes(self, waiting: bool = False) -> LaneReading:
        """Halting and vehicle counts of every lane in ``config.lanes`` (at decision steps), and
        their waiting times when ``waiting``."""
        self._api()
        calls, lanes = self._fast, self.config.lanes
        halting = np.fromiter(map(calls.lane_halting, lanes), dtype=np.int64, count=len(lanes))
        vehicles = np.fromiter(map(calls.lane_vehicles, lanes), dtype=np.int64, count=len(lanes))
        waits = None
        if waiting:
            waits = np.fromiter(map(calls.lane_waiting, lanes), dtype=np.float64, count=len(lanes))
        return LaneReading(time=self.time(), halting=halting, vehicles=vehicles, waiting=waits)

    def vehicles_near_end(self, metres: float, only: np.ndarray | None = None) -> np.ndarray:
        """Vehicles on every lane of ``config.lanes`` whose front is at most ``metres`` before
        the lane's end (its stop line, for an incoming lane), halting or moving, shape
        (len(lanes),), int64: what a detector of that length at the stop line counts. ``only``:
        the indices of the lanes to count (default: all); the others read 0, unread."""
        lane, vehicle = self._api().lane, self._api().vehicle
        counts = np.zeros(len(self.config.lanes), dtype=np.int64)
        for i in range(len(self.config.lanes)) if only is None else only:
            lane_id = self.config.lanes[i]
            start = lane.getLength(lane_id) - metres
            counts[i] = sum(vehicle.getLanePosition(v) >= start for v in lane.getLastStepVehicleIDs(lane_id))
        return counts

    def read_backlog(self, edges: tuple[str, ...]) -> np.ndarray:
        """Vehicles waiting to be inserted onto each of ``edges`` (their departure is delayed:
        no room where they would enter), shape (len(edges),), int64: SUMO's insertion backlog,
        which no lane count sees."""
        pending = self._api().edge.getPendingVehicles
        return np.fromiter((len(pending(e)) for e in edges), dtype=np.int64, count=len(edges))

    def time(self) -> float:
        """Current simulation time in seconds."""
        return float(self._api().simulation.getTime())

    def set_signal_state(self, tls_id: str, state: str) -> None:
        """Show ``state`` (one character per controlled link, e.g. ``"GGrr"``) at ``tls_id``."""
        sumo = self._api()
        try:
            sumo.trafficlight.setRedYellowGreenState(tls_id, state)
        except self._errors[0] as err:
            raise SimulationError(f"could not set signal {tls_id!r} to {state!r}: {err}") from err

    def set_program(self, tls_id: str, program_id: str) -> None:
        """Hand ``tls_id`` to SUMO's own signal program ``program_id`` (from the network or an
        additional file)."""
        sumo = self._api()
        try:
            sumo.trafficlight.setProgram(tls_id, program_id)
        except self._errors[0] as err:
            raise SimulationError(f"traffic light {tls_id!r} has no program {program_id!r}: {err}") from err

    def screenshot(self, path: Path) -> None:
        """sumo-gui only: save the view as a PNG at ``path`` during the next simulated second."""
        if not self.config.gui:
            raise SimulationError("screenshots need the sumo-gui simulation (SimConfig.gui=True)")
        width, height = self.config.window
        self._api().gui.screenshot("View #0", str(path), width, height)

    def vehicle_positions(self) -> np.ndarray:
        """(x, y) of every vehicle in the network now, shape (vehicles, 2), metres."""
        vehicle = self._api().vehicle
        positions = [vehicle.getPosition(v) for v in vehicle.getIDList()]
        return np.array(positions, dtype=float).reshape(-1, 2)

    def signal_state(self, tls_id: str) -> str:
        """The signal state SUMO shows now at ``tls_id``."""
        return str(self._api().trafficlight.getRedYellowGreenState(tls_id))

    def trip_statistics(self) -> dict[str, float]:
        """SUMO's running trip averages over arrived vehicles: ``time_loss`` (s), ``duration`` (s),
        ``depart_delay`` (s), ``waiting_time`` (s stopped, speed < 0.1 m/s) and ``count``
        (vehicles)."""
        sumo = self._api()
        keys = {
            "time_loss": "device.tripinfo.timeLoss",
            "duration": "device.tripinfo.duration",
            "depart_delay": "device.tripinfo.departDelay",
            "waiting_time": "device.tripinfo.waitingTime",
            "count": "device.tripinfo.count",
        }
        return {name: float(sumo.simulation.getParameter("", key)) for name, key in keys.items()}

    def trip_totals(self) -> dict[str, float]:
        """Per-vehicle totals so far from SUMO's trip records, over every scheduled vehicle:
        arrived (its tripinfo), still driving (its trip so far) or never inserted (waiting to
        depart), as RESCO's delay and ``--tripinfo-output.write-unfinished`` count them.

        Returns seconds summed over vehicles, and ``vehicles``:

        - ``delay``: time loss + departure delay;
        - ``travel_time``: from the scheduled departure to the arrival (or to now): duration +
          departure delay;
        - ``waiting_time``: seconds stopped on the way (speed < 0.1 m/s) + departure delay;
        - ``depart_delay``: the departure delay alone, so that ``delay - depart_delay`` is the
          time loss of every scheduled vehicle (the ``time_loss`` metric averages the arrived
          ones only).

        A never-inserted vehicle adds the time since its scheduled departure to each.
        """
        sumo = self._api()
        trips = self.trip_statistics()
        count = int(trips["count"])
        arrived = {
            "delay": trips["time_loss"] + trips["depart_delay"],
            "travel_time": trips["duration"] + trips["depart_delay"],
            "waiting_time": trips["waiting_time"] + trips["depart_delay"],
            "depart_delay": trips["depart_delay"],
        }
        totals = {k: v * count if count else 0.0 for k, v in arrived.items()}
        vehicle, now = sumo.vehicle, self.time()
        running = vehicle.getIDList()
        waited = [vehicle.getDepartDelay(v) for v in running]
        totals["delay"] += sum(vehicle.getTimeLoss(v) + w for v, w in zip(running, waited, strict=True))
        totals["travel_time"] += sum(
            now - vehicle.getDeparture(v) + w for v, w in zip(running, waited, strict=True)
        )
        totals["waiting_time"] += sum(
            float(vehicle.getParameter(v, "device.tripinfo.waitingTime")) + w
            for v, w in zip(running, waited, strict=True)
        )
        totals["depart_delay"] += sum(waited)
        pending = sumo.simulation.getPendingVehicles()  # their departure delay runs until now
        held = sum(vehicle.getDepartDelay(v) for v in pending)
        for key in totals:
            totals[key] += held
        return {**{k: float(v) for k, v in totals.items()}, "vehicles": count + len(running) + len(pending)}

    def waiting_rings(self, stuck_s: float = 60.0) -> list[list[str]]:
        """Deadlocks: rings of vehicles that have each stood for more than ``stuck_s`` s and each
        of which is the leader of the one before it (the vehicle it brakes for, looked up 30 m
        ahead), so none can move first. With teleports off only the end of the episode breaks
        one (SUMO's ``--ignore-junction-blocker`` frees vehicles waiting for a junction foe, not
        for the vehicle in front). Each ring once, as its vehicle ids in leader order; [] when
        none. Cost: one waiting-time read per vehicle, one leader read per standing vehicle."""
        vehicle = self._api().vehicle
        standing = {v for v in vehicle.getIDList() if vehicle.getWaitingTime(v) > stuck_s}
        rings: list[list[str]] = []
        seen: set[str] = set()
        for start in sorted(standing):
            path, current = [], start
            while current in standing and current not in seen and current not in path:
                path.append(current)
                leader = vehicle.getLeader(current, 30.0)
                current = leader[0] if leader and leader[0] else None
            if current in path:
                rings.append(path[path.index(current) :])
            seen.update(path)
        return rings

    def release_ring(self, ring: list[str]) -> str | None:
        """Break one deadlock ring (:meth:`waiting_rings`) by moving one of its vehicles on,
        as SUMO's teleport would, but this one vehicle only: the one that has stood longest
        (ties: the larger id) jumps along its own route to the first later edge that holds no
        vehicle of the ring and has a gap for it (its length plus two minimum gaps, metres) on
        a lane its class may use that leads on to the next edge of its route, as SUMO's
        teleport chooses (``MSVehicleTransfer``: the lanes that continue onto the next edge,
        then the freest); it lands, standing, in the middle of the widest such gap. Only on an
        edge where none of the lanes its class may use leads on (a route SUMO would not have
        loaded) may it land on any of them. Its trip goes on (its time loss keeps counting);
        the vehicle behind it can then move. Returns the moved vehicle's id, or None when no
        later edge of its route has room (the ring stands until the next try). Each move is
        appended to :attr:`releases`: ``time`` (s), ``vehicle``, ``from_lane``, ``to_lane`` and
        ``leads_on`` (whether ``to_lane`` has a connection to the edge after it on the vehicle's
        route; True when it lands on its last edge)."""
        api = self._api()
        vehicle, lanes = api.vehicle, api.lane
        ring_edges = {vehicle.getRoadID(v) for v in ring}
        mover = max(ring, key=lambda v: (vehicle.getWaitingTime(v), v))
        route, index = vehicle.getRoute(mover), vehicle.getRouteIndex(mover)
        length, vclass = vehicle.getLength(mover), vehicle.getVehicleClass(mover)
        need = length + 2 * vehicle.getMinGap(mover)
        for position in range(index + 1, len(route)):
            edge = route[position]
            if edge in ring_edges:
                continue
            after = route[position + 1] if position + 1 < len(route) else None
            edge_lanes = (f"{edge}_{i}" for i in range(api.edge.getLaneNumber(edge)))
            allowed = {lane: lanes.getAllowed(lane) for lane in edge_lanes}  # () = every class
            usable = [lane for lane, classes in allowed.items() if not classes or vclass in classes]
            leading = [lane for lane in usable if self._leads_to(lane, after)]
            widest: tuple[float, str, float] | None = None  # (gap in m, lane, front position)
            for lane in leading or usable:
                occupied = sorted(
                    (vehicle.getLanePosition(v) - vehicle.getLength(v), vehicle.getLanePosition(v))
                    for v in lanes.getLastStepVehicleIDs(lane)
                )
                bounds = [0.0, *(x for span in occupied for x in span), lanes.getLength(lane)]
                for rear, front in zip(bounds[0::2], bounds[1::2], strict=True):
                    if front - rear >= need and (widest is None or front - rear > widest[0]):
                        widest = (front - rear, lane, (rear + front + length) / 2)
            if widest is not None:
                from_lane, to_lane = vehicle.getLaneID(mover), widest[1]
                try:
                    vehicle.moveTo(mover, to_lane, widest[2], MOVE_TELEPORT)
                except self._errors as err:
                    raise SimulationError(f"could not move {mover} out of a deadlock ring: {err}") from err
                self.releases.append(
                    {
                        "time": self.time(),
                        "vehicle": mover,
                        "from_lane": from_lane,
                        "to_lane": to_lane,
                        "leads_on": to_lane in leading,
                    }
                )
                return mover
        return None

    def _leads_to(self, lane: str, edge: str | None) -> bool:
        """Whether ``lane`` has a connection onto ``edge`` (True for None: the route ends)."""
        api = self._api()
        return edge is None or edge in {api.lane.getEdgeID(link[0]) for link in api.lane.getLinks(lane)}

    def delay(self) -> tuple[float, int]:
        """Delay so far, in the manner of the RESCO benchmark: (total seconds, vehicles); see
        :meth:`trip_totals`. Mean delay = total / vehicles."""
        totals = self.trip_totals()
        return totals["delay"], int(totals["vehicles"])

    @property
    def api(self) -> ModuleType:
        """The libsumo module of the live simulation, for controllers that need more than the
        reads above (SUMO's own signal programs, direct queries in tests)."""
        return self._api()
