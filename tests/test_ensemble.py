"""Snapshot ensembles: the mean of a training's validated Q-networks as one more candidate model
(``TrainConfig.ensemble``), its checkpoint, and the controller that acts on it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from marl_tsc.controllers import DQNController
from marl_tsc.dqn import DQNConfig, MeanQNetwork, QNetwork
from marl_tsc.evaluation import validate
from marl_tsc.learner import (
    best_checkpoint,
    ensemble_state,
    load_checkpoint,
    model_description,
    model_identity,
    q_network,
    validated_checkpoint,
)
from marl_tsc.presets import load_preset
from marl_tsc.training import TrainConfig, train


def test_the_ensemble_acts_on_the_mean_of_its_members_q_values():
    torch.manual_seed(0)
    members = [QNetwork(6, 3, (8,)), QNetwork(6, 3, (8,))]
    obs = torch.randn(5, 6)
    expected = (members[0](obs) + members[1](obs)) / 2
    assert torch.allclose(MeanQNetwork(members)(obs), expected)
    with pytest.raises(ValueError, match="differ"):
        MeanQNetwork([QNetwork(6, 3, (8,)), QNetwork(6, 4, (8,))])


def _config(out, ensemble, episodes=3):
    return TrainConfig(
        net="single",
        demand="P1",
        episodes=episodes,
        seed=2,
        env_options={"horizon": 150, "delta": 5},
        dqn=DQNConfig(optimizer="adam", learning_rate=1e-3, batch_size=16),
        checkpoint=out / "model.pt",
        validate_every=1,
        validation_runs=2,
        keep_validated=True,
        ensemble=ensemble,
    )


def _scored(ensemble_score):
    """The real validation for single models; ``ensemble_score`` for an ensemble, to steer which
    candidate wins. Records every ensemble it was asked to score."""
    seen = []

    def score(q_network, obs_scale, env_kwargs, runs, metric):
        if isinstance(q_network, MeanQNetwork):
            seen.append(validate(q_network, obs_scale, env_kwargs, runs, metric))
            return ensemble_score if ensemble_score is not None else seen[-1]
        return validate(q_network, obs_scale, env_kwargs, runs, metric)

    return score, seen


def test_training_keeps_the_ensemble_of_the_last_validated_models_when_it_validates_best(tmp_path):
    score, seen = _scored(ensemble_score=-1.0)  # below any queue: the ensemble wins
    learner = train(_config(tmp_path / "kept", ensemble=2), score)
    plain = train(_config(tmp_path / "plain", ensemble=0), validate)
    assert [r["return"] for r in learner.log] == [r["return"] for r in plain.log]  # the same training
    assert ["validation_queue_ensemble" in r for r in learner.log] == [False, False, True]
    assert learner.log[-1]["validation_queue_ensemble"] == -1.0 and len(seen) == 1
    best = load_checkpoint(best_checkpoint(tmp_path / "kept" / "model.pt"))
    assert best["extra"]["ensemble"] == {"episodes": [2, 3], "validation": -1.0, "kept": True}
    assert model_description(best) == "ensemble of episodes 2 3"
    members = [load_checkpoint(validated_checkpoint(tmp_path / "kept" / "model.pt", e)) for e in (2, 3)]
    for member, weights in zip(members, best["ensemble"], strict=True):
        assert all(torch.equal(member["q"][k], weights[k]) for k in weights)

    # the controller acts on the mean of the two validated models' Q-values
    controller = DQNController(best_checkpoint(tmp_path / "kept" / "model.pt"))
    obs = np.random.default_rng(0).random((4, controller.obs_dim)).astype(np.float32)
    means = np.mean([DQNController(validated_checkpoint(tmp_path / "kept" / "model.pt", e)).q_values(obs)
                     for e in (2, 3)], axis=0)  # fmt: skip
    assert np.allclose(controller.q_values(obs), means, atol=1e-6)
    assert controller.model_id not in {model_identity(m) for m in members}
    # built afterwards from the kept checkpoints, it is the same model
    rebuilt = ensemble_state(members)
    assert "buffer" not in rebuilt and model_identity(rebuilt) == controller.model_id
    assert torch.allclose(q_network(rebuilt)(torch.from_numpy(obs)), controller.q(torch.from_numpy(obs)))
    other_env = {
        **members[0],
        "extra": {**members[0]["extra"], "env": {**members[0]["extra"]["env"], "delta": 10}},
    }
    with pytest.raises(ValueError, match="share shape, network settings and trained env options"):
        ensemble_state([other_env, members[1]])
    # the real score of that ensemble is what validation gives its checkpoint's controller
    assert seen[0] == pytest.approx(
        validate(controller.q, controller.obs_scale, _config(tmp_path, 2).env_kwargs(), 2)
    )


def test_an_ensemble_that_validates_worse_is_not_kept(tmp_path):
    score, seen = _scored(ensemble_score=1e9)
    learner = train(_config(tmp_path, ensemble=2), score)
    assert len(seen) == 1  # asked once, after the last validation
    best = load_checkpoint(best_checkpoint(tmp_path / "model.pt"))
    assert "ensemble" not in best  # a single model, written before the ensemble was scored
    assert load_checkpoint(tmp_path / "model.pt")["extra"]["ensemble"]["kept"] is False
    singles = [r["validation_queue"] for r in learner.log]
    assert learner.best_validation == min(singles)
    assert best["counters"]["episode"] == 1 + singles.index(min(singles))
    assert model_description(best) == f"episode {1 + singles.index(min(singles))}"


def test_a_resumed_training_builds_the_same_ensemble(tmp_path):
    straight = train(_config(tmp_path / "straight", ensemble=2), validate)
    train(_config(tmp_path / "resumed", ensemble=2, episodes=2), validate)
    resumed = train(_config(tmp_path / "resumed", ensemble=2), validate)  # episode 3 after a restart
    assert resumed.log[-1]["validation_queue_ensemble"] == straight.log[-1]["validation_queue_ensemble"]
    assert [e for e, _ in resumed.snapshots] == [2, 3]


@pytest.mark.parametrize(
    ("train_table", "message"),
    [
        ("ensemble = 1", "0 \\(no ensemble\\) or an int >= 2"),
        ("validate_every = 0\nensemble = 3", "validate_every"),
    ],
)
def test_a_preset_with_a_bad_ensemble_is_refused_by_name(tmp_path, train_table, message):
    path = tmp_path / "bad.toml"
    path.write_text(f'extends = "resco"\n\n[train]\n{train_table}\n')
    with pytest.raises(ValueError, match=message) as err:
        load_preset(path)
    assert "bad.toml" in str(err.value)
