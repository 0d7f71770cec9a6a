"""Settings take effect, read back from where they act: SUMO program parameters from SUMO, env
and learner options from their results, seed ranges from the calls that use them, the
replication's verdicts from a hand-made table, and learning from a policy that beats random."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from marl_tsc import evaluation, paper, seeds
from marl_tsc.controllers import make_controller
from marl_tsc.dqn import DQNConfig, QNetwork, huber, learn_step, make_optimizer
from marl_tsc.env import TrafficSignalEnv
from marl_tsc.episode import run_episode
from marl_tsc.evaluation import evaluate, validate
from marl_tsc.presets import load_preset
from marl_tsc.scenario import resolve
from marl_tsc.stats import paired
from marl_tsc.topology import read_network
from marl_tsc.training import TrainConfig, train

LANES = [f"{a}-C_{i}" for a in "NESW" for i in range(3)]
ENTRY_EDGES = ("N-C", "E-C", "S-C", "W-C")  # the single intersection's incoming edges


def _program_env(make_env, name, **options):
    scenario = resolve("single", "P1")
    controller = make_controller(name, **options)
    extra = controller.env_options(scenario, read_network(scenario.net_file), {"horizon": 60})
    env = make_env(horizon=60, **extra)
    env.reset(seed=0)
    return env, env.simulation.api


@pytest.mark.parametrize(
    ("name", "options", "params"),
    [
        ("actuated", {"max_gap": 4.0, "passing_time": 2.5}, {"max-gap": "4", "passing-time": "2.5"}),
        (
            "delay_based",
            {"min_time_loss": 2.0, "detector_range": 80.0},
            {"minTimeloss": "2", "detectorRange": "80"},
        ),
    ],
)
def test_sumo_program_parameters_reach_sumo(make_env, name, options, params):
    _, api = _program_env(make_env, name, min_green=7.0, max_green=40.0, **options)
    (logic,) = [p for p in api.trafficlight.getAllProgramLogics("C") if p.programID == "marl_tsc"]
    assert api.trafficlight.getProgram("C") == "marl_tsc"
    assert logic.type == {"actuated": 3, "delay_based": 5}[name]  # SUMO's TrafficLightType
    for key, value in params.items():  # a misspelt key would read back empty
        assert api.trafficlight.getParameter("C", key) == value, key
    greens = [p for p in logic.phases if "y" not in p.state]
    assert {(p.minDur, p.maxDur) for p in greens} == {(7.0, 40.0)}
    yellows = [p for p in logic.phases if "y" in p.state]
    assert yellows and all(p.duration == 3 for p in yellows)  # the env's yellow


def test_program_yellow_follows_the_env(make_env):
    scenario = resolve("single", "P1")
    extra = make_controller("fixed").env_options(scenario, read_network(scenario.net_file), {"yellow": 4})
    env = make_env(horizon=60, yellow=4, **extra)
    env.reset(seed=0)
    (logic,) = [
        p for p in env.simulation.api.trafficlight.getAllProgramLogics("C") if p.programID == "marl_tsc"
    ]
    assert {p.duration for p in logic.phases if "y" in p.state} == {4}


def test_neg_queue_reward_is_minus_the_halting_vehicles_read_in_sumo(make_env):
    env = make_env(horizon=300, reward="neg_queue")
    env.reset(seed=2)
    api, rng, seen = env.simulation.api, np.random.default_rng(1), 0
    while env.agents:
        obs, rewards, _, _, _ = env.step({"C": int(rng.integers(8))})
        now = sum(api.lane.getLastStepHaltingNumber(lane) for lane in LANES) if env.agents else obs["C"].sum()
        assert rewards["C"] == pytest.approx(-now)
        seen += now > 0
    assert seen > 5


def test_squared_queue_reward_sums_each_lanes_halting_vehicles_squared(make_env):
    env = make_env(horizon=300, reward="neg_queue_squared")
    env.reset(seed=2)
    api, seen = env.simulation.api, 0
    while env.agents:
        _, rewards, _, _, _ = env.step({"C": 0})  # one phase: queues grow on the others
        if not env.agents:
            break
        queues = np.array([api.lane.getLastStepHaltingNumber(lane) for lane in LANES], dtype=float)
        assert rewards["C"] == pytest.approx(-np.square(queues).sum())
        seen += queues.max() > 1  # a lane with two or more: the square differs from the count
    assert seen > 5


def test_waiting_reward_and_observation_are_sumos_lane_waiting_times(make_env):
    env = make_env(horizon=300, reward="neg_wait", observation="queue_moving_wait_phase")
    assert env.observation_space("C").shape == (3 * 12 + 8 + 1,)
    env.reset(seed=2)
    api, seen = env.simulation.api, 0
    while env.agents:
        obs, rewards, _, _, _ = env.step({"C": 0})  # one phase: the other approaches wait
        if not env.agents:
            break
        waits = [api.lane.getWaitingTime(lane) for lane in LANES]
        assert rewards["C"] == pytest.approx(-sum(waits), rel=1e-5)
        assert obs["C"][24:36] == pytest.approx(np.array(waits) / 60, rel=1e-5)
        seen += sum(waits) > 0
    assert seen > 5
    plain = make_env(horizon=60)
    assert not plain._read_waiting, "the default observation and reward do not pay for the read"


def _halting_and_backlog(api) -> tuple[int, int]:
    """The single intersection's halting vehicles on its incoming lanes, and its insertion
    backlog (vehicles waiting to enter onto its entry edges), read straight from SUMO."""
    queues = sum(api.lane.getLastStepHaltingNumber(lane) for lane in LANES)
    return queues, sum(len(api.edge.getPendingVehicles(edge)) for edge in ENTRY_EDGES)


def test_backlog_reward_and_observation_count_the_vehicles_waiting_to_be_inserted(make_env):
    env = make_env(horizon=900, reward="neg_queue_backlog", observation="queue_moving_backlog_phase")
    assert env.observation_space("C").shape == (2 * 12 + 1 + 8 + 1,)
    assert env.layout.edges == ENTRY_EDGES
    env.reset(seed=2)
    api, seen = env.simulation.api, 0
    while env.agents:
        obs, rewards, _, _, _ = env.step({"C": 0})  # one phase: the others spill out of the network
        if not env.agents:
            break
        queues, backlog = _halting_and_backlog(api)
        assert rewards["C"] == -(queues + backlog)
        assert obs["C"][24] == backlog
        seen += backlog > 0
    assert seen > 20
    assert not make_env(horizon=60)._read_backlog, (
        "the default observation and reward do not pay for the read"
    )


def test_pressure_backlog_reward_is_the_pressure_minus_the_insertion_backlog(make_env):
    env = make_env(horizon=900, reward="pressure_backlog")
    assert env._read_backlog, "the reward reads the backlog"
    env.reset(seed=2)
    api, seen = env.simulation.api, 0
    outgoing_lanes = env.network.junctions["C"].outgoing_lanes
    while env.agents:
        _, rewards, _, _, _ = env.step({"C": 0})  # one phase: the others spill out of the network
        if not env.agents:
            break
        queues, backlog = _halting_and_backlog(api)
        outgoing = sum(api.lane.getLastStepHaltingNumber(lane) for lane in outgoing_lanes)
        assert rewards["C"] == outgoing - queues - backlog
        seen += backlog > 0
    assert seen > 20


def test_capped_backlog_reward_counts_the_backlog_up_to_ten_vehicles(make_env):
    env = make_env(horizon=900, reward="neg_queue_capped_backlog")
    assert env._read_backlog, "the reward reads the backlog"
    env.reset(seed=2)
    api, below, above = env.simulation.api, 0, 0
    while env.agents:
        _, rewards, _, _, _ = env.step({"C": 0})  # one phase: the others spill out of the network
        if not env.agents:
            break
        queues, backlog = _halting_and_backlog(api)
        assert rewards["C"] == -(queues + min(backlog, 10))
        below += 0 < backlog < 10
        above += backlog > 10
    assert below > 0 and above > 20, "the run must see a backlog on both sides of the cap"


def test_switch_cost_reward_charges_five_vehicles_for_each_change_of_green(make_env):
    env = make_env(horizon=600, reward="neg_queue_capped_backlog_switch")
    assert env._read_backlog, "the reward reads the backlog"
    _, infos = env.reset(seed=2)
    api, switched, held = env.simulation.api, 0, 0
    for step in range(200):
        phase = infos["C"]["phase"]
        action = 0 if step % 6 < 3 else 1  # three steps on each of two phases
        _, rewards, _, _, infos = env.step({"C": action})
        if not env.agents:
            break
        queues, backlog = _halting_and_backlog(api)
        change = infos["C"]["phase"] != phase
        assert rewards["C"] == -(queues + min(backlog, 10)) - 5.0 * change
        switched, held = switched + change, held + (not change)
    assert switched > 10 and held > 10, "the run must both change its green and hold it"


def test_time_to_teleport_takes_effect(make_env):
    def teleports(seconds):
        env = make_env(horizon=400, time_to_teleport=seconds)
        env.reset(seed=0)
        while env.agents:  # one phase forever: the other approaches stand still
            _, _, _, _, infos = env.step({"C": 0})
        return infos["C"]["metrics"]["teleports"]

    assert teleports(-1) == 0 and teleports(30) > 0


def _batch(obs, reward):
    return {
        "obs": np.asarray(obs, np.float32),
        "actions": np.zeros(len(obs), np.int64),
        "rewards": np.asarray(reward, np.float32),
        "next_obs": np.asarray(obs, np.float32),
        "terminated": np.ones(len(obs), np.float32),
        "next_mask": np.ones((len(obs), 2), np.int8),
        "steps": np.ones(len(obs), np.float32),
    }


def _zero_network():
    q = QNetwork(1, 2, (4,))
    for p in q.parameters():
        torch.nn.init.zeros_(p)
    return q


def test_reward_scale_scales_the_target():
    for scale in (1.0, 0.1):
        q = _zero_network()
        config = DQNConfig(reward_scale=scale, batch_size=2, buffer_size=2)
        loss = learn_step(
            q, _zero_network(), make_optimizer(q, config), _batch([[1.0], [1.0]], [3.0, 3.0]), config
        )
        # Q = 0 everywhere and terminal transitions: the loss is huber(0, scale * 3)
        assert loss == pytest.approx(huber(torch.zeros(1), torch.tensor([3.0 * scale])).item())


def test_obs_scale_scales_what_the_network_sees():
    q = QNetwork(1, 2, (4,))
    seen = []
    q.register_forward_pre_hook(lambda _, args: seen.append(args[0].clone()))
    config = DQNConfig(obs_scale=0.1, batch_size=1, buffer_size=1)
    learn_step(q, QNetwork(1, 2, (4,)), make_optimizer(q, config), _batch([[5.0]], [0.0]), config)
    assert seen and all(torch.allclose(x, torch.tensor([[0.5]])) for x in seen)


def test_grad_clip_bounds_the_step():
    def step_norm(clip):
        torch.manual_seed(0)
        q = QNetwork(1, 2, (4,))
        before = torch.cat([p.detach().flatten().clone() for p in q.parameters()])
        config = DQNConfig(
            optimizer="sgd", learning_rate=1.0, momentum=0.0, grad_clip=clip, batch_size=1, buffer_size=1
        )
        learn_step(q, QNetwork(1, 2, (4,)), make_optimizer(q, config), _batch([[50.0]], [1000.0]), config)
        return float((torch.cat([p.detach().flatten() for p in q.parameters()]) - before).norm())

    assert step_norm(0.01) == pytest.approx(0.01, rel=1e-4) and step_norm(None) > 1.0


def test_each_use_draws_seeds_from_its_own_range(monkeypatch, tmp_path):
    drawn: list[int] = []
    # episodes here, in this process, so the spy sees them (isolation: tests/test_isolation.py)
    monkeypatch.setattr(evaluation, "in_fresh_simulator", lambda fn, arg: fn(arg))
    reset = TrafficSignalEnv.reset
    monkeypatch.setattr(
        TrafficSignalEnv,
        "reset",
        lambda self, seed=None, options=None: (drawn.append(seed), reset(self, seed, options))[1],
    )
    dqn = DQNConfig(batch_size=8, buffer_size=64)
    config = TrainConfig(
        episodes=2,
        seed=3,
        env_options={"horizon": 60},
        dqn=dqn,
        validate_every=1,
        validation_runs=2,
        fresh_episodes=False,  # training episodes here too (rollouts: fresh episodes)
    )
    train(config, validate)
    evaluate("single", ["P1"], ["lqf"], 2, tmp_path, workers=1, env_options={"horizon": 60}, progress=False)
    training = [seeds.training_seed(3, e) for e in range(2)]
    validating = [seeds.validation_seed(r) for r in range(2)]
    evaluating = [seeds.evaluation_seed(r) for r in range(2)]
    assert drawn == [training[0], *validating, training[1], *validating, *evaluating]
    assert len({*training} & {*validating, *evaluating}) == 0


def test_replication_verdicts_on_a_hand_made_table():
    # three seeds' models against one benchmark on P1, 3 paired runs each: seed 0 lower on every
    # run, seed 1 higher on every run, seed 2 lower on average but not significantly
    bench = (2.0, 2.1, 1.9)
    models = {0: (1.0, 1.1, 0.9), 1: (3.0, 3.2, 2.8), 2: (1.0, 2.9, 1.4)}
    rows = [{"controller": "fixed", "demand": "P1", "seed": run, "avg_queue": b, "avg_wait": 10 * b}
            for run, b in enumerate(bench)]  # fmt: skip
    for seed, values in models.items():
        rows += [{"controller": paper.seed_label(seed), "demand": "P1", "seed": run, "avg_queue": m,
                  "avg_wait": 10 * m} for run, m in enumerate(values)]  # fmt: skip
    pairs = paired(rows, ["avg_queue", "avg_wait"], "fixed")
    verdict = paper.seeds_verdict(pairs)
    assert (verdict["seeds"], verdict["better"], verdict["worse"]) == (3, 1, 1)
    # improvement = 100 (2 - model mean) / 2: seed 0 +50%, seed 1 -50%, seed 2 +11.67%
    assert verdict["avg_queue_pct_max"] == pytest.approx(50.0) and verdict[
        "avg_queue_pct_min"
    ] == pytest.approx(-50.0)
    assert verdict["avg_queue_pct"] == pytest.approx((50.0 - 50.0 + 100 * (2.0 - 5.3 / 3) / 2.0) / 3)
    verdicts = {r["demand"]: r for r in paper.beats_benchmarks({"fixed": pairs})}
    assert (verdicts["P1"]["better"], verdicts["P1"]["worse"]) == (1, 1)
    assert verdicts["P2"]["seeds"] == 0  # no rows on P2: no verdict, not a crash


def test_generalisation_pairs_each_training_pattern_with_the_reference():
    trained = {"dqn_P1_s0": ("P1", 0), "dqn_P2_s0": ("P2", 0)}
    rows = []
    for demand in paper.TEST_PATTERNS:
        for run in range(3):
            rows.append(
                {
                    "controller": "max_pressure",
                    "demand": demand,
                    "seed": run,
                    "avg_queue": 1.0 + run / 10,
                    "avg_wait": 10.0,
                }
            )
            rows.append(
                {
                    "controller": "dqn_P1_s0",
                    "demand": demand,
                    "seed": run,
                    "avg_queue": 0.5 + run / 10,
                    "avg_wait": 5.0,
                }
            )
            rows.append(
                {
                    "controller": "dqn_P2_s0",
                    "demand": demand,
                    "seed": run,
                    "avg_queue": 2.0 + run / 10,
                    "avg_wait": 20.0,
                }
            )
    cells = {(g["train"], g["test"]): g for g in paper.generalisation(rows, trained)}
    assert all(
        cells[("P1", d)]["better"] == 1 and cells[("P1", d)]["worse"] == 0 for d in paper.TEST_PATTERNS
    )
    assert all(
        cells[("P2", d)]["better"] == 0 and cells[("P2", d)]["worse"] == 1 for d in paper.TEST_PATTERNS
    )
    assert cells[("P3", "P1")]["seeds"] == 0  # no P3 model in this table


def test_a_short_training_beats_random_by_a_margin():
    """30 episodes of 300 s with the robust preset (seed 0, about 5 s): the greedy policy's mean
    queue on 5 validation seeds is under half of the random policy's (measured 0.42 vs 1.27)."""
    spec = load_preset("robust")
    env_options = {**spec.env, "horizon": 300}
    config = TrainConfig(episodes=30, seed=0, env_options=env_options, dqn=replace(spec.dqn, eps_decay=500.0))
    learned = validate(train(config).q, spec.dqn.obs_scale, config.env_kwargs(), 5)
    env = TrafficSignalEnv(net="single", demand="P1", **env_options)
    policy = make_controller("random")
    random_queue = np.mean(
        [run_episode(env, policy, seeds.validation_seed(r))["avg_queue"] for r in range(5)]
    )
    env.close()
    assert learned < 0.5 * random_queue, (learned, random_queue)
