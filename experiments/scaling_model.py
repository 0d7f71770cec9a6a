"""How a benchmark's wall time would fall with more workers, from its own measured task times.

    python -m experiments.scaling_model results/resco --workers 1 2 4 8 16 32 64

A benchmark runs two pools one after the other: the trainings with the baselines' tuning
episodes behind them, then the evaluation episodes. This replays both with ``W`` workers, each
taking the next task in the order the benchmark submits them (trainings largest network first,
then episodes) as soon as it is free, using each task's measured wall seconds:

- a training: from its first episode's start to its last checkpoint (``training.csv``'s first
  ``wall_s`` before the first replay segment's time, to the newest file of its model folder;
  the folder must come from one uninterrupted call);
- an episode: its row's ``wall_s`` in ``tuning/episodes.csv`` and ``eval/episodes.csv``.

The model leaves out what does not scale with workers (starting processes, writing reports) and
assumes a task takes as long on a larger machine as it did here. Its floor is the longest
training: no number of workers finishes the first pool sooner. Prints a Markdown table and the
measured wall seconds of the call when ``report.md`` has them.
"""

from __future__ import annotations

import argparse
import csv
import heapq
import re
from pathlib import Path


def training_seconds(models: Path) -> list[float]:
    """Wall seconds of each training of a scenario's ``models/`` folder, largest first."""
    seconds = []
    for folder in sorted(p for p in models.iterdir() if p.is_dir()):
        segments = sorted((folder / "model.replay").glob("*.pt"), key=lambda p: p.stat().st_mtime)
        with (folder / "training.csv").open() as handle:
            first = next(csv.DictReader(handle))
        if not segments:
            continue
        start = segments[0].stat().st_mtime - float(first["wall_s"])
        end = max(p.stat().st_mtime for p in folder.rglob("*") if p.is_file())
        seconds.append(end - start)
    return seconds


def episode_seconds(path: Path) -> list[float]:
    """``wall_s`` of every row of an ``episodes.csv`` (none when it is missing)."""
    if not path.is_file():
        return []
    with path.open() as handle:
        return [float(row["wall_s"]) for row in csv.DictReader(handle)]


def makespan(tasks: list[float], workers: int) -> float:
    """Seconds until ``workers`` workers, each taking the next task in order when free, finish."""
    free = [0.0] * workers
    for seconds in tasks:
        start = heapq.heappop(free)
        heapq.heappush(free, start + seconds)
    return max(free)


def measured_wall(benchmark: Path) -> str:
    """The report's sentence on its wall time, or an empty string."""
    report = benchmark / "report.md"
    if not report.is_file():
        return ""
    match = re.search(r"Wall time of this call: [^\n]*", report.read_text())
    return match[0] if match else ""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("benchmark", type=Path, help="a benchmark's --out folder")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32, 64])
    args = parser.parse_args(argv)
    scenarios = sorted(p for p in args.benchmark.iterdir() if (p / "models").is_dir())
    if not scenarios:
        print(f"error: {args.benchmark} holds no benchmark scenario (SCENARIO/models/)")
        return 2
    trainings = sorted((s for sc in scenarios for s in training_seconds(sc / "models")), reverse=True)
    tuning = [s for sc in scenarios for s in episode_seconds(sc / "tuning" / "episodes.csv")]
    evaluation = [s for sc in scenarios for s in episode_seconds(sc / "eval" / "episodes.csv")]
    print(
        f"{len(trainings)} trainings (longest {trainings[0]:.0f} s, sum {sum(trainings):.0f} s), "
        f"{len(tuning)} tuning episodes ({sum(tuning):.0f} s), "
        f"{len(evaluation)} evaluation episodes ({sum(evaluation):.0f} s)"
    )
    print("| workers | first pool s | evaluation s | total s | speed-up over 1 |")
    print("|---|---|---|---|---|")
    one = makespan(trainings + tuning, 1) + makespan(evaluation, 1)
    for workers in args.workers:
        first, second = makespan(trainings + tuning, workers), makespan(evaluation, workers)
        total = first + second
        print(f"| {workers} | {first:.0f} | {second:.0f} | {total:.0f} | {one / total:.2f} |")
    floor = trainings[0] + max(evaluation, default=0.0)
    print(f"floor (the longest training, then the longest evaluation episode): {floor:.0f} s")
    wall = measured_wall(args.benchmark)
    if wall:
        print(f"measured: {wall}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
