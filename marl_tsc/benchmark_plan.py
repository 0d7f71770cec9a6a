"""The benchmark's plan: the models to train and the evaluations to run, every scenario read
and checked before anything is simulated (:func:`plan_benchmark`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from marl_tsc.env import TrafficSignalEnv
from marl_tsc.pipeline import EvaluationPlan, ModelJob, training_config
from marl_tsc.presets import Preset
from marl_tsc.protocols import BASELINES, LEARNER, REFERENCE, map_timing
from marl_tsc.scenario import DEFAULT_PATTERN, is_named, resolve


def _scenario_name(env: TrafficSignalEnv) -> str:
    return env.scenario.name.replace("/", "__")


def plan_benchmark(
    preset: Preset,
    nets: Sequence[str],
    seeds: Sequence[int],
    out: Path,
    runs: int,
    episodes: int | None,
    progress: bool = False,
    baselines: tuple[str, ...] = BASELINES,
    protocol: str = "resco",
) -> tuple[list[ModelJob], list[EvaluationPlan], dict[str, str]]:
    """The models to train and the evaluations to run; every scenario is read (and refused with
    its reason) before anything is simulated. Returns jobs, plans and net -> scenario name.

    Plans keep the order of ``nets``. Jobs are ordered longest first: the scenarios with the
    most agents (signalised junctions: a proxy for an episode's cost that needs no
    simulation) train first, ties in the order of ``nets``, each scenario's seeds in the order
    of ``seeds``. So with fewer workers than jobs the trainings that start last are the short
    ones, and fewer cores idle at the end while one long training finishes. Each training is
    deterministic given its job, so the order changes wall time only.

    Each scenario runs at ``protocol``'s step and yellow for its map (:func:`map_timing`; the
    preset's own where the protocol's table does not list the map): its training, tuning and
    evaluation alike (``ModelJob.config.env_options``, ``EvaluationPlan.env_options``)."""
    plans, names, agents, labels_of, timings = [], {}, {}, {}, {}
    default = (preset.env.get("delta", 10), preset.env.get("yellow", 3))
    for net in nets:
        timing = map_timing(protocol, resolve(net).name, default)
        env = TrafficSignalEnv(net=net, **{**preset.env, **timing})
        name = _scenario_name(env)
        timings[net] = timing
        if name in names.values():
            raise ValueError(f"--net names scenario {name!r} twice")
        names[net], agents[net] = name, len(env.possible_agents)
        labels = {f"{LEARNER}_s{seed}": f"{name}/{LEARNER}_s{seed}" for seed in seeds}
        labels_of[net] = labels
        # a generated or shipped network is evaluated on the demand it trains on (its default
        # pattern); a .sumocfg brings its own routes
        demands = (DEFAULT_PATTERN,) if is_named(net) else None
        plans.append(
            EvaluationPlan(
                net,
                demands,
                (*labels, *baselines),
                runs,
                out / name / "eval",
                REFERENCE,
                models=labels,
                env_options=timing,
            )
        )
    jobs = []
    for net in sorted(nets, key=lambda n: -agents[n]):
        name, labels = names[net], labels_of[net]
        for seed in seeds:
            folder = out / name / "models" / f"s{seed}"
            config = training_config(
                preset,
                net,
                None,
                seed,
                folder / "model.pt",
                episodes=episodes,
                env_options=timings[net],
                progress=progress,
                progress_position=len(jobs),
            )
            jobs.append(ModelJob(labels[f"{LEARNER}_s{seed}"], config, folder / "training.csv"))
    return jobs, plans, names
