"""Tune baselines on validation seeds, by the rule the learner's model is selected with.

Every configuration of a baseline's grid (its options' candidate values, the grid is their
product) runs on the validation seeds (``200000 + r``, never the evaluation seeds); per baseline
the configuration with the lowest mean of the selection metric is kept. The learner's checkpoints
are selected the same way (preset ``[train]``: ``validate_every``, ``validation_runs``,
``validation_metric``), so a baseline gets its own search on the same seeds.

:data:`CITY_GRIDS` is the grid the benchmark (:mod:`marl_tsc.benchmark`) searches on real
networks, where every light keeps its own program's greens; ``experiments/tune_baselines.py``
searches a larger one on the paper intersection.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from marl_tsc.evaluation import Evaluation, EvaluationRun, run_evaluation
from marl_tsc.evaluation_files import METRICS
from marl_tsc.seeds import VALIDATION_BASE

Grid = dict[str, list]

CITY_GRIDS: dict[str, Grid] = {
    "max_pressure": {"weighting": ["link", "movement", "lane"], "upstream": [False, True]},
    "max_wave": {"range_m": [50.0, 100.0, 200.0], "min_green": [0.0, 10.0], "upstream": [False, True]},
    "lqf": {"upstream": [False, True]},
    "actuated": {"max_gap": [2.0, 3.0, 5.0], "min_green": [5.0, 10.0], "max_green": [30.0, 60.0]},
    "delay_based": {"min_time_loss": [0.5, 1.0, 2.0], "min_green": [5.0, 10.0], "max_green": [30.0, 60.0]},
    "fixed": {},
}
"""Per baseline, every option's candidate values on real networks (45 configurations; each
controller's defaults are one of them). ``upstream`` (max-pressure, lqf) needs an env that
watches upstream lanes; ``fixed`` is each network's own program and has nothing to tune."""


@dataclass
class Tuning:
    """What :func:`tune` found: ``rows`` (per configuration: ``label``, ``baseline``, ``options``
    as JSON, and the mean of every metric over the validation runs) and ``best`` (baseline ->
    the row of its best configuration)."""

    rows: list[dict]
    best: dict[str, dict]

    @property
    def selected(self) -> dict[str, dict[str, Any]]:
        """Baseline -> the options of its best configuration."""
        return {baseline: json.loads(row["options"]) for baseline, row in self.best.items()}


def configurations(grids: dict[str, Grid]) -> dict[str, tuple[str, dict]]:
    """Label -> (baseline, options) for every point of every grid; a baseline with an empty grid
    has one configuration, its defaults (label: the baseline's name)."""
    out = {}
    for baseline, grid in grids.items():
        for values in itertools.product(*grid.values()):
            options = dict(zip(grid, values, strict=True))
            label = "__".join([baseline, *(f"{k}={_text(v)}" for k, v in options.items())])
            out[label] = (baseline, options)
    return out


def _text(value: object) -> str:
    return (
        "-".join(f"{v:g}" for v in value)
        if isinstance(value, list)
        else f"{value:g}"
        if isinstance(value, float)
        else str(value)
    )


def without_upstream(grids: dict[str, Grid]) -> dict[str, Grid]:
    """``grids`` with ``upstream = True`` left out: for an env that watches no upstream lanes."""
    kept = {}
    for baseline, grid in grids.items():
        kept[baseline] = {k: [v for v in vs if not (k == "upstream" and v is True)] for k, vs in grid.items()}
    return kept


class TuningRun:
    """A tuning opened, with its validation runs still to run: :func:`tune` in steps, so that
    another caller's pool can run them (the benchmark runs them beside its trainings).
    ``evaluation`` is the :class:`~marl_tsc.evaluation.EvaluationRun` of every configuration;
    :meth:`select` reads the finished evaluation. The arguments are :func:`tune`'s."""

    def __init__(
        self,
        net: str,
        demands: Sequence[str] | None,
        grids: dict[str, Grid],
        runs: int,
        out: Path,
        *,
        metric: str = "delay",
        env_options: dict | None = None,
    ) -> None:
        if metric not in METRICS:
            raise ValueError(f"tuning metric {metric!r} unknown; expected one of {list(METRICS)}")
        self.grids, self.metric, self.out = grids, metric, Path(out)
        self.configs = configurations(grids)
        options = {}
        for label, (baseline, opts) in self.configs.items():
            options[label] = {
                "controller": baseline,
                **{k: tuple(v) if isinstance(v, list) else v for k, v in opts.items()},
            }
        self.evaluation = EvaluationRun(
            net,
            demands,
            list(self.configs),
            runs,
            out,
            seed=VALIDATION_BASE,
            reference=None,
            env_options=env_options,
            controller_options=options,
        )

    def select(self, result: Evaluation) -> Tuning:
        """Per baseline the configuration with the lowest mean metric over every validation run
        of ``result`` (this run's finished evaluation; all demands together). RuntimeError if
        any of its episodes failed."""
        if result.failures:
            raise RuntimeError(f"{len(result.failures)} tuning episodes failed; see {self.out / 'report.md'}")
        rows = []
        for label, (baseline, opts) in self.configs.items():
            mine = [r for r in result.rows if r["controller"] == label]
            means = {m: math.fsum(float(r[m]) for r in mine) / len(mine) for m in METRICS}  # exact sum
            rows.append({"label": label, "baseline": baseline, "options": json.dumps(opts), **means})
        best = {
            baseline: min((r for r in rows if r["baseline"] == baseline), key=lambda r: r[self.metric])
            for baseline in self.grids
        }
        return Tuning(rows, best)


def tune(
    net: str,
    demands: Sequence[str] | None,
    grids: dict[str, Grid],
    runs: int,
    out: Path,
    *,
    metric: str = "delay",
    env_options: dict | None = None,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
) -> Tuning:
    """Run every configuration of ``grids`` for ``runs`` validation runs on ``net`` / ``demands``
    into ``out`` (an evaluation folder; it resumes) and select, per baseline, the one with the
    lowest mean ``metric`` over all of them (all demands together)."""
    run = TuningRun(net, demands, grids, runs, out, metric=metric, env_options=env_options)
    result = run_evaluation(
        run.evaluation, workers=workers, progress=progress, backend=backend, address=address
    )
    return run.select(result)
