"""One place for every seed: training, validation and evaluation SUMO seeds never overlap.

| use                  | SUMO seed                                  | range                      |
|----------------------|--------------------------------------------|----------------------------|
| evaluation run r     | ``100_000 + r``                            | r < 100_000                |
| validation run r     | ``200_000 + r``                            | r < 100_000                |
| training episode e   | ``1_000_000 + 10_000 * seed + e``          | e < 10_000, seed >= 0      |

The experiment ``seed`` also seeds Python's, numpy's and torch's generators of a training run.
"""

from __future__ import annotations

EVALUATION_BASE = 100_000
VALIDATION_BASE = 200_000
TRAINING_BASE = 1_000_000
MAX_RUNS = 100_000
MAX_EPISODES = 10_000


def evaluation_seed(run: int) -> int:
    """SUMO seed of evaluation run ``run`` (the same for every controller)."""
    if not 0 <= run < MAX_RUNS:
        raise ValueError(f"evaluation run must be in [0, {MAX_RUNS}), got {run}")
    return EVALUATION_BASE + run


def validation_seed(run: int) -> int:
    """SUMO seed of validation run ``run`` (model selection; disjoint from evaluation)."""
    if not 0 <= run < MAX_RUNS:
        raise ValueError(f"validation run must be in [0, {MAX_RUNS}), got {run}")
    return VALIDATION_BASE + run


def training_seed(seed: int, episode: int) -> int:
    """SUMO seed of training episode ``episode`` of the run with experiment seed ``seed``."""
    if seed < 0 or not 0 <= episode < MAX_EPISODES:
        raise ValueError(f"need seed >= 0 and 0 <= episode < {MAX_EPISODES}, got {seed}, {episode}")
    return TRAINING_BASE + MAX_EPISODES * seed + episode
