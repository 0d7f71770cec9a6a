"""The DQN learner: targets, loss, replay, exploration, checkpoints, on real SUMO episodes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from torch import nn

from marl_tsc.controllers import ControllerError, DQNController, make_controller
from marl_tsc.dqn import (
    DQNConfig,
    QNetwork,
    ReplayBuffer,
    epsilon,
    huber,
    learning_rate,
    q_rows,
    select_actions,
    td_target,
)
from marl_tsc.episode import run_episode
from marl_tsc.evaluation import validate
from marl_tsc.learner import (
    ADDED_OPTIONS,
    best_checkpoint,
    learner_from_checkpoint,
    load_checkpoint,
    model_identity,
    model_to_use,
    trained_env_options,
    validated_checkpoint,
)
from marl_tsc.metrics import PROFILE_KEYS, without_profile
from marl_tsc.training import TrainConfig, train

TINY_ENV = {"horizon": 100}
TINY_DQN = {"batch_size": 8, "buffer_size": 64}


class TableQ(nn.Module):
    """Q-values looked up by the first observation entry (a row index)."""

    def __init__(self, table):
        super().__init__()
        self.table = torch.tensor(table, dtype=torch.float32)

    def forward(self, obs):
        return self.table[obs[..., 0].long()]


def _batch(**overrides):
    batch = {
        "next_obs": torch.tensor([[0.0], [1.0]]),
        "rewards": torch.tensor([1.0, -2.0]),
        "terminated": torch.tensor([0.0, 0.0]),
        "next_mask": torch.ones(2, 3, dtype=torch.int8),
    }
    batch.update(overrides)
    return batch


def test_double_dqn_target_by_hand():
    online = TableQ([[1.0, 5.0, 3.0], [4.0, 0.0, 2.0]])
    target = TableQ([[10.0, 2.0, 7.0], [1.0, 8.0, 6.0]])
    y = td_target(online, target, _batch(), gamma=0.5, double=True)
    # row 0: online picks action 1, target values it 2; row 1: online picks 0, target says 1
    assert y.tolist() == pytest.approx([1.0 + 0.5 * 2.0, -2.0 + 0.5 * 1.0])
    y = td_target(online, target, _batch(), gamma=0.5, double=False)
    assert y.tolist() == pytest.approx([1.0 + 0.5 * 10.0, -2.0 + 0.5 * 8.0])
    mask = torch.tensor([[1, 0, 1], [1, 1, 1]], dtype=torch.int8)  # action 1 invalid in row 0
    y = td_target(online, target, _batch(next_mask=mask), gamma=0.5, double=True)
    assert y.tolist() == pytest.approx([1.0 + 0.5 * 7.0, -2.0 + 0.5 * 1.0])
    y = td_target(online, target, _batch(terminated=torch.tensor([1.0, 0.0])), gamma=0.5, double=True)
    assert y[0].item() == pytest.approx(1.0)  # no bootstrap from a terminal state


def test_huber_loss_values():
    x = torch.zeros(3)
    assert huber(x, torch.tensor([0.5, 0.0, 0.0])).item() == pytest.approx(0.125 / 3)
    assert huber(x, torch.tensor([3.0, 0.0, 0.0])).item() == pytest.approx(2.5 / 3)
    assert huber(x, torch.tensor([-1.0, 0.0, 0.0])).item() == pytest.approx(0.5 / 3)


def test_replay_ring_wraps_around():
    buffer = ReplayBuffer(capacity=5, n_agents=1, obs_dim=2, n_actions=3)
    for step in range(7):
        obs = np.full((1, 2), step, np.float32)
        buffer.add(
            obs, np.array([step % 3]), np.array([step], np.float32), obs + 1, np.zeros(1), np.ones((1, 3))
        )
    assert len(buffer) == 5 and buffer.full and buffer.pos == 2
    assert buffer.rewards[:, 0].tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]  # the two oldest overwritten


def test_replay_state_is_a_snapshot_of_tensors_and_old_numpy_states_still_load():
    buffer = ReplayBuffer(capacity=8, n_agents=2, obs_dim=3, n_actions=4)  # 4 slots of 2 agents
    for step in range(3):
        obs = np.full((2, 3), step, np.float32)
        mask = np.array([[1, 1, 0, 0], [1, 1, 1, 1]], np.int8)
        buffer.add(obs, np.array([step % 2, 1]), np.full(2, step, np.float32), obs + 1, np.zeros(2), mask)
    state = buffer.state_dict()
    assert all(isinstance(state[k], torch.Tensor) for k in ReplayBuffer.ARRAYS)  # saved as raw bytes
    buffer.add(obs, np.array([0, 0]), np.full(2, 99.0, np.float32), obs, np.zeros(2), mask)
    assert 99.0 not in state["rewards"]  # a copy: later transitions do not reach the snapshot

    for saved in (state, {k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in state.items()}):
        restored = ReplayBuffer(capacity=8, n_agents=2, obs_dim=3, n_actions=4)
        restored.load_state_dict(saved)  # this format, and the numpy arrays of older checkpoints
        assert (restored.pos, restored.full, len(restored)) == (3, False, 6)
        for name in ReplayBuffer.ARRAYS:
            array = getattr(restored, name)
            assert isinstance(array, np.ndarray) and array.dtype == getattr(buffer, name).dtype
        assert restored.rewards[:, 0].tolist() == [0.0, 1.0, 2.0, 0.0]
        assert restored.next_mask[0].tolist() == mask.tolist()


def test_replay_samples_every_agents_transitions_uniformly():
    buffer = ReplayBuffer(capacity=40, n_agents=4, obs_dim=1, n_actions=2)
    for step in range(10):
        ids = np.arange(4, dtype=np.float32) + 4 * step  # a unique id per (step, agent)
        buffer.add(ids[:, None], np.zeros(4, int), ids, ids[:, None], np.zeros(4), np.ones((4, 2)))
    assert len(buffer) == 40
    sample = buffer.sample(40_000, np.random.default_rng(0))["rewards"].astype(int)
    counts = np.bincount(sample, minlength=40)
    assert counts.min() > 0.8 * 1000 and counts.max() < 1.2 * 1000


def test_epsilon_schedule_endpoints():
    config = DQNConfig()
    assert epsilon(0, config) == pytest.approx(0.9)
    assert epsilon(10**7, config) == pytest.approx(0.05)
    values = [epsilon(k, config) for k in range(0, 30_000, 1000)]
    assert all(a > b for a, b in itertools.pairwise(values))


def test_learning_rate_is_constant_or_falls_linearly_then_stays():
    assert learning_rate(10**6, DQNConfig(learning_rate=0.01)) == 0.01  # no lr_end: the paper's constant
    config = DQNConfig(learning_rate=1e-3, lr_end=1e-4, lr_decay_decisions=1000)
    assert learning_rate(0, config) == pytest.approx(1e-3)
    assert learning_rate(500, config) == pytest.approx(5.5e-4)
    assert learning_rate(1000, config) == pytest.approx(1e-4)
    assert learning_rate(10**6, config) == pytest.approx(1e-4)
    with pytest.raises(ValueError, match="lr_end"):
        DQNConfig(lr_end=0.0)
    with pytest.raises(ValueError, match="lr_decay_decisions"):
        DQNConfig(lr_end=1e-4, lr_decay_decisions=0)


def test_training_steps_with_the_scheduled_learning_rate():
    """The optimizer takes each step with the schedule's rate: a schedule that stays at
    ``learning_rate`` trains bit for bit as the constant rate does, a falling one otherwise."""

    def trained(**dqn):
        config = DQNConfig(optimizer="adam", learning_rate=1e-2, **TINY_DQN, **dqn)
        return train(TrainConfig(episodes=1, seed=3, env_options={"horizon": 300}, dqn=config))

    constant, flat = trained(), trained(lr_end=1e-2, lr_decay_decisions=5)
    falling = trained(lr_end=1e-5, lr_decay_decisions=5)
    assert falling.updates > 5 and falling.decisions > 5
    assert falling.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5)
    assert constant.optimizer.param_groups[0]["lr"] == 1e-2
    pairs = list(zip(constant.q.parameters(), flat.q.parameters(), falling.q.parameters(), strict=True))
    assert all(torch.equal(a, b) for a, b, _ in pairs)
    assert not all(torch.equal(a, c) for a, _, c in pairs)


def test_batched_forward_equals_per_agent_forward():
    torch.manual_seed(0)
    q = QNetwork(12, 8)
    obs = torch.rand(9, 12) * 10
    batched = q(obs)
    for i in range(9):
        assert torch.allclose(batched[i], q(obs[i]), atol=1e-6)


@pytest.mark.parametrize("dueling", [False, True])
def test_per_agent_network_keeps_each_agents_weights_apart(dueling):
    torch.manual_seed(0)
    q = QNetwork(5, 3, (8, 8), dueling=dueling, n_agents=3)
    obs = torch.rand(4, 3, 5)  # (batch, agents, obs_dim)
    out = q(obs)
    assert out.shape == (4, 3, 3)
    changed = obs.clone()
    changed[:, 1] += 1.0
    moved = (q(changed) - out).abs().sum(dim=(0, 2))
    assert moved[1] > 0 and moved[0] == 0 and moved[2] == 0  # only agent 1's Q-values move
    q(obs)[:, 0, 0].sum().backward()  # a loss on agent 0 alone (one action: dueling centres A)
    for parameter in q.parameters():
        assert parameter.grad[0].abs().sum() > 0 and parameter.grad[1:].abs().sum() == 0
    rows = obs.reshape(12, 5)  # three envs' decisions stacked, agents in order
    assert torch.allclose(q_rows(q, rows), out.reshape(12, 3))
    with pytest.raises(ValueError, match="3 agents got 4"):
        q_rows(q, rows[:4])


def test_per_agent_replay_samples_whole_slots():
    buffer = ReplayBuffer(capacity=30, n_agents=3, obs_dim=2, n_actions=2)
    for step in range(4):
        obs = np.array([[step, a] for a in range(3)], np.float32)
        buffer.add(obs, np.zeros(3), np.arange(3, dtype=np.float32), obs, np.zeros(3), np.ones((3, 2)))
    batch = buffer.sample(16, np.random.default_rng(0), per_agent=True)
    assert batch["obs"].shape == (16, 3, 2) and batch["rewards"].shape == (16, 3)
    assert (batch["obs"][:, :, 1] == np.arange(3)).all()  # column a holds agent a's transitions
    assert (batch["rewards"] == np.arange(3)).all()


def test_action_selection_respects_masks_and_draws_per_agent():
    torch.manual_seed(0)
    q = QNetwork(3, 4)
    obs = np.random.default_rng(0).random((5, 3)).astype(np.float32)
    mask = np.array([[1, 1, 1, 1], [0, 1, 0, 0], [1, 0, 0, 1], [1, 1, 0, 0], [0, 0, 1, 1]], np.int8)
    rng = np.random.default_rng(1)
    greedy = select_actions(q, obs, mask, 0.0, rng)
    assert all(mask[i, a] for i, a in enumerate(greedy))
    explored = np.array([select_actions(q, obs, mask, 1.0, rng) for _ in range(200)])
    assert all(mask[i, a] for row in explored for i, a in enumerate(row))
    assert len({tuple(row) for row in explored}) > 20  # agents explore independently


def _config(tmp_path, episodes, name="ckpt.pt", **dqn):
    return TrainConfig(
        net="single",
        demand="P1",
        episodes=episodes,
        seed=3,
        env_options=dict(TINY_ENV),
        dqn=DQNConfig(**{**TINY_DQN, **dqn}),
        checkpoint=tmp_path / name,
    )


def test_truncation_keeps_bootstrapping(tmp_path):
    agent = train(_config(tmp_path, 1))
    stored = len(agent.buffer) // agent.buffer.n_agents
    assert stored == agent.decisions  # every decision stored, including the truncated last one
    assert not agent.buffer.terminated[:stored].any()
    assert agent.log[0]["seconds"] == 100


def test_checkpoint_resume_is_identical_to_uninterrupted_training(tmp_path):
    straight = train(_config(tmp_path, 3, "straight.pt"))
    train(_config(tmp_path, 2, "resumed.pt"))
    resumed = train(_config(tmp_path, 3, "resumed.pt"))
    for a, b in zip(straight.q.state_dict().values(), resumed.q.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert [without_profile(r) for r in straight.log] == [without_profile(r) for r in resumed.log]

    loaded = learner_from_checkpoint(tmp_path / "straight.pt")
    obs = np.random.default_rng(0).random((1, 12)).astype(np.float32) * 5
    mask = np.ones((1, 8), np.int8)
    assert loaded.act(obs, mask).tolist() == straight.act(obs, mask).tolist()  # same RNG state too
    assert loaded.decisions == straight.decisions and loaded.episode == 3


def test_dqn_controller_runs_under_the_evaluation_loop(tmp_path, make_env):
    train(_config(tmp_path, 1))
    controller = make_controller("rl", controller="dqn", checkpoint=str(tmp_path / "ckpt.pt"))
    assert isinstance(controller, DQNController)
    env = make_env(horizon=200)
    metrics = run_episode(env, controller, seed=4)
    assert metrics["seconds"] == 200


class PreferPhaseZero(nn.Module):
    def forward(self, obs):
        q = torch.zeros((obs.shape[0], 8))
        q[:, 0] = 10.0
        q[:, 3] = 5.0  # the second choice
        return q


@pytest.mark.parametrize("max_green", [None, 30.0])
def test_max_green_ends_a_green_the_model_would_hold(tmp_path, make_env, max_green):
    train(_config(tmp_path, 1))
    controller = DQNController(tmp_path / "ckpt.pt", max_green=max_green)
    controller.q = PreferPhaseZero()
    env = make_env(net="single", demand="P1", horizon=300, delta=5, timing="fixed_step")
    observations, infos = env.reset(seed=1)
    controller.reset(env, 1)
    current, since, chosen = None, 0.0, []
    while env.agents:
        phase, now = infos["C"]["phase"], infos["C"]["time"]
        current, since = (phase, since) if phase == current else (phase, now)
        action = controller.act(observations, infos)["C"]
        chosen.append(action)
        if max_green is not None and now - since >= max_green:
            assert action == (3 if phase == 0 else 0), "forced off, to the best other phase"
        else:
            assert action == 0, "the model's own choice"
        observations, _, _, _, infos = env.step({"C": action})
    assert (3 in chosen) == (max_green is not None), "alone, the model holds its favourite phase"
    with pytest.raises(ControllerError, match="max_green must be a time > 0 s"):
        DQNController(tmp_path / "ckpt.pt", max_green=0)


def test_bad_checkpoint_is_named(tmp_path):
    bad = tmp_path / "junk.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"junk\.pt is not a marl_tsc checkpoint"):
        DQNController(bad)
    with pytest.raises(FileNotFoundError, match=r"missing\.pt"):
        DQNController(tmp_path / "missing.pt")


def test_validation_keeps_the_best_model_and_leaves_training_unchanged(tmp_path):
    def run(validate_every, out, keep_validated=False):
        config = TrainConfig(
            net="single",
            demand="P1",
            episodes=3,
            seed=2,
            env_options={"horizon": 150, "delta": 5},
            dqn=DQNConfig(optimizer="adam", learning_rate=1e-3, batch_size=16),
            checkpoint=out / "model.pt",
            validate_every=validate_every,
            validation_runs=2,
            keep_validated=keep_validated,
        )
        return train(config, validate if validate_every else None)

    plain = run(0, tmp_path / "plain")
    checked = run(1, tmp_path / "validated")
    sparse = run(2, tmp_path / "sparse", keep_validated=True)  # validates after episode 2 and the last, 3
    assert [row["validation_queue"] is not None for row in sparse.log] == [False, True, True]
    kept = sorted(p.name for p in (tmp_path / "sparse").glob("model.ep*.pt"))
    assert kept == ["model.ep0002.pt", "model.ep0003.pt"]  # every validated model, no other
    assert (
        load_checkpoint(validated_checkpoint(tmp_path / "sparse" / "model.pt", 2))["counters"]["episode"] == 2
    )
    assert not list((tmp_path / "validated").glob("model.ep*.pt"))
    assert [r["return"] for r in sparse.log] == [r["return"] for r in checked.log]  # the same training
    scores = [row["validation_queue"] for row in checked.log]
    assert all(isinstance(score, float) for score in scores)  # validated after every episode
    assert checked.best_validation == min(scores)
    best = load_checkpoint(best_checkpoint(tmp_path / "validated" / "model.pt"))
    assert best["counters"]["episode"] == checked.best_episode == 1 + scores.index(min(scores))
    assert model_to_use(tmp_path / "validated" / "model.pt").name == "model.best.pt"
    assert model_to_use(tmp_path / "plain" / "model.pt").name == "model.pt"
    drop = {*PROFILE_KEYS, "validation_queue"}
    assert [{k: v for k, v in r.items() if k not in drop} for r in checked.log] == [
        {k: v for k, v in r.items() if k not in drop} for r in plain.log
    ]  # validation draws nothing from the training's generators


def test_n_step_target_discounts_by_the_steps_taken():
    online = TableQ([[1.0, 5.0, 3.0], [4.0, 0.0, 2.0]])
    target = TableQ([[10.0, 2.0, 7.0], [1.0, 8.0, 6.0]])
    y = td_target(online, target, _batch(steps=torch.tensor([3.0, 1.0])), gamma=0.5, double=True)
    assert y.tolist() == pytest.approx([1.0 + 0.125 * 2.0, -2.0 + 0.5 * 1.0])


def test_dueling_head_is_value_plus_centred_advantage():
    torch.manual_seed(0)
    q = QNetwork(4, 3, hidden=(5,), dueling=True)
    obs = torch.rand(6, 4)
    features = q.net(obs)
    advantage = q.advantage(features)
    expected = q.value(features) + advantage - advantage.mean(dim=-1, keepdim=True)
    assert torch.allclose(q(obs), expected)
    assert torch.allclose(q(obs).mean(dim=-1), q.value(features).squeeze(-1), atol=1e-6)


def _stored(tmp_path, name, **dqn):
    """One short episode without learning (batch larger than the episode): the same actions
    whatever n_step is, so the buffers differ only by how rewards are summed."""
    config = DQNConfig(batch_size=64, buffer_size=64, gamma=0.5, **dqn)
    agent = train(
        TrainConfig(episodes=1, seed=4, env_options={"horizon": 100}, dqn=config, checkpoint=tmp_path / name)
    )
    assert agent.updates == 0
    filled = agent.buffer.pos
    return {
        k: getattr(agent.buffer, k)[:filled, 0] for k in ("obs", "actions", "rewards", "next_obs", "steps")
    }


def test_n_step_transitions_sum_the_next_rewards(tmp_path):
    one = _stored(tmp_path, "one.pt")
    three = _stored(tmp_path, "three.pt", n_step=3)
    r, t = one["rewards"], len(one["rewards"])
    assert t >= 5 and len(three["rewards"]) == t  # every decision is stored once
    assert three["actions"].tolist() == one["actions"].tolist()
    assert three["obs"].tolist() == one["obs"].tolist()
    for k in range(t):
        steps = min(3, t - k)  # the last two decisions have fewer rewards left in the episode
        assert three["steps"][k] == steps
        assert three["rewards"][k] == pytest.approx(sum(0.5**j * r[k + j] for j in range(steps)))
        assert three["next_obs"][k].tolist() == one["next_obs"][k + steps - 1].tolist()
    assert r.any()  # the rewards are not all zero, so the sums are tested


def test_validation_needs_a_validate_function(tmp_path):
    config = TrainConfig(episodes=1, env_options=TINY_ENV, dqn=DQNConfig(**TINY_DQN), validate_every=1)
    with pytest.raises(ValueError, match="validate_every > 0 needs a validate function"):
        train(config)


def test_a_checkpoint_evaluates_in_the_env_it_was_trained_in(tmp_path):
    """A model trained at delta 5 with the robust observation runs at delta 5 with no flags,
    and an option that contradicts its training is refused, naming both values."""
    from marl_tsc import evaluation

    env_options = {**TINY_ENV, "delta": 5, "observation": "queue_moving_phase"}
    train(
        TrainConfig(
            episodes=1, env_options=env_options, dqn=DQNConfig(**TINY_DQN), checkpoint=tmp_path / "m.pt"
        )
    )
    options = {"dqn": {"checkpoint": str(tmp_path / "m.pt")}}
    (task,) = evaluation.plan(
        "single", ["P1"], ["dqn"], runs=1, env_options=TINY_ENV, controller_options=options
    )
    assert task.env_options["delta"] == 5 and task.env_options["observation"] == "queue_moving_phase"
    row = evaluation.episode_task(task)
    assert row["throughput"] > 0 and row["model"] == DQNController(tmp_path / "m.pt").model_id != ""
    with pytest.raises(ValueError, match=r"delta=10 \(trained with delta=5\)"):
        evaluation.plan(
            "single", ["P1"], ["dqn"], runs=1, env_options={"delta": 10}, controller_options=options
        )


def test_dueling_n_step_model_trains_and_is_a_controller(tmp_path, make_env):
    config = DQNConfig(dueling=True, n_step=3, **TINY_DQN)
    train(TrainConfig(episodes=1, env_options=TINY_ENV, dqn=config, checkpoint=tmp_path / "m.pt"))
    controller = DQNController(tmp_path / "m.pt")
    assert controller.q.dueling
    metrics = run_episode(make_env(**TINY_ENV), controller, seed=5)
    assert metrics["seconds"] == 100
    with pytest.raises(ValueError, match="n_step must be >= 1, got 0"):
        DQNConfig(n_step=0)


def test_resuming_a_checkpoint_of_another_observation_is_named(tmp_path):
    config = TrainConfig(
        episodes=1, env_options=TINY_ENV, dqn=DQNConfig(**TINY_DQN), checkpoint=tmp_path / "m.pt"
    )
    train(config)
    other = TrainConfig(
        episodes=2,
        env_options={**TINY_ENV, "observation": "queue_phase"},
        dqn=DQNConfig(**TINY_DQN),
        checkpoint=tmp_path / "m.pt",
    )
    with pytest.raises(
        ValueError, match=r"m.pt was trained on another network or observation: .*'obs_dim': 12"
    ):
        train(other)


def test_a_models_identity_survives_options_added_later():
    """A checkpoint written before ``timing`` and ``upstream`` existed hashes like the same model
    recording their defaults, so its evaluation rows stay valid; other values hash apart."""
    q = QNetwork(4, 3, (8,)).state_dict()
    old = {
        "q": q,
        "config": {"hidden": [8]},
        "shape": [4, 3, 1],
        "extra": {"env": {"delta": 10, "yellow": 3}},
    }
    new = {**old, "extra": {"env": {"delta": 10, "yellow": 3, **ADDED_OPTIONS}}}
    fixed = {**old, "extra": {"env": {"delta": 10, "yellow": 3, "timing": "fixed_step", "upstream": 0.0}}}
    assert trained_env_options(old) == trained_env_options(new)  # a reader asks for the defaults
    assert model_identity(old) == model_identity(new) != model_identity(fixed)
