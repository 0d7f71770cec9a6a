"""BenchMARL trains on the env: MAPPO and QMIX on the heterogeneous `mixed` network, masks honoured.

On `mixed` the T-junctions have 3 or 4 of 8 (padded) actions and the env refuses any other, so
a run that completes sent none; the tests also check every collected action against its mask
and read the episode's metrics from the collected infos.
"""

from __future__ import annotations

import math
import tempfile

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("benchmarl")

from benchmarl.algorithms import MappoConfig, QmixConfig  # noqa: E402
from benchmarl.experiment import Callback, Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

from marl_tsc.benchmarl_task import marl_tsc_task  # noqa: E402
from marl_tsc.torchrl_env import GROUP  # noqa: E402

ENV = {"net": "mixed", "demand": "P1", "horizon": 200}


class Collect(Callback):
    """Keeps every collected batch (BenchMARL pickles callbacks: a module-level class)."""

    def __init__(self) -> None:
        super().__init__()
        self.batches = []

    def on_batch_collected(self, batch) -> None:
        self.batches.append(batch.clone())


def _benchmarl_run(algorithm: str) -> list:
    """Two iterations of a BenchMARL algorithm on `mixed`; returns the collected batches."""
    collect = Collect()
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = 2
    config.on_policy_collected_frames_per_batch = config.off_policy_collected_frames_per_batch = 40
    config.on_policy_n_envs_per_worker = config.off_policy_n_envs_per_worker = 1
    config.on_policy_minibatch_size = 20
    config.on_policy_n_minibatch_iters = 2
    config.off_policy_n_optimizer_steps = 2
    config.off_policy_train_batch_size = 16
    config.off_policy_init_random_frames = 0
    config.evaluation = False
    config.loggers = []
    config.create_json = False
    config.checkpoint_interval = 0
    config.render = False
    config.save_folder = tempfile.mkdtemp()
    algorithm_config = {"mappo": MappoConfig, "qmix": QmixConfig}[algorithm].get_from_yaml()
    experiment = Experiment(
        task=marl_tsc_task(**ENV),
        algorithm_config=algorithm_config,
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
        callbacks=[collect],
    )
    before = [p.detach().clone() for p in experiment.policy.parameters()]
    experiment.run()
    after = list(experiment.policy.parameters())
    assert experiment.n_iters_performed == 2 and experiment.total_frames == 80
    assert any(not torch.equal(b, a) for b, a in zip(before, after, strict=True)), "the policy was trained"
    return collect.batches


@pytest.mark.parametrize("algorithm", ["mappo", "qmix"])
def test_benchmarl_trains_on_the_heterogeneous_network(algorithm):
    batches = _benchmarl_run(algorithm)
    batch = torch.cat(batches)
    masks, actions = batch[GROUP, "action_mask"], batch[GROUP, "action"]
    assert not masks.all()
    assert masks.gather(-1, actions.unsqueeze(-1)).all(), "no action outside its mask"
    done = batch["next", "done"].squeeze(-1)
    assert done.sum() >= 2, "80 frames of a 200-s episode end episodes"
    delays = batch["next", GROUP, "info", "episode_delay"][done]
    assert all(math.isfinite(d) and d > 0 for d in delays.flatten().tolist())
