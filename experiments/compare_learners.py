"""Learner variants side by side: benchmark output folders of one protocol, one row per variant
and scenario (docs/ablation.md, "City learner").

    python -m experiments.compare_learners base=results/resco_fresh \
        pressure=results/abl_resco_unblock_pressure --out results/compare_learners.md

Each ``NAME=FOLDER`` is a ``python -m marl_tsc.benchmark`` output. Per variant, scenario and
training seed it reads the model selection's validation delays (``models/sN/training.csv``,
column ``validation_delay``, s/veh) and the evaluation episodes (``eval/episodes.csv``). Columns:

- selected validation delay: the lowest validation check of each seed (the model selection
  keeps it), mean ± std over seeds, and the worst seed: what a variant is chosen on;
- gridlocked checks: validation checks above 100 s/veh, over all seeds;
- best episode: the lowest training episode's delay (RESCO's number), mean over seeds;
- eval delay: the mean over the evaluation runs, mean over seeds (the benchmark's number);
- paired vs the first variant: per seed, the mean over evaluation seeds of (this variant's
  delay - the first variant's delay on the same seed), 95% CI; reported, never chosen on.
  The first variant is the reference; only seeds and evaluation seeds both folders have count;
- below the best baseline: the reference folder's baseline with the lowest ``delay_eval`` (its
  ``summary.csv``; tuned there when that run tuned), and on how many seeds this variant is below
  it with a paired 95% CI under 0 (same evaluation seeds).

A name may be given twice (``base=results/resco_fresh base=results/resco_i21_fresh``): for each
scenario the first folder that has it is that name's.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from marl_tsc.files import read_csv, write_text
from marl_tsc.stats import ci_text, paired_differences

GRIDLOCK_DELAY = 100.0
"""s/veh: a validation check above this counts as gridlocked (docs/ablation.md, "City learner")"""


def seeds_of(folder: Path, scenario: str) -> dict[int, dict]:
    """training seed -> {"validation": [...], "best_episode": float, "eval": {eval seed: delay}}."""
    out: dict[int, dict] = {}
    episodes = read_csv(folder / scenario / "eval" / "episodes.csv")
    for model in sorted((folder / scenario / "models").glob("s*")):
        seed = int(model.name[1:])
        log = read_csv(model / "training.csv")
        checks = [float(r["validation_delay"]) for r in log if r.get("validation_delay")]
        runs = {int(r["seed"]): float(r["delay"]) for r in episodes if r["controller"] == f"dqn_s{seed}"}
        if checks and runs:
            best = min(float(r["delay"]) for r in log)
            out[seed] = {"validation": checks, "best_episode": best, "eval": runs}
    return out


def best_baseline(folder: Path, scenario: str) -> tuple[str, dict[int, float]] | None:
    """(name, evaluation seed -> delay) of the baseline with the lowest delay_eval in
    ``folder/summary.csv`` for ``scenario``; None without baselines."""
    rows = [
        r
        for r in read_csv(folder / "summary.csv")
        if r["scenario"] == scenario and r["controller"] != "dqn" and r["delay_eval"]
    ]
    if not rows:
        return None
    name = min(rows, key=lambda r: float(r["delay_eval"]))["controller"]
    episodes = read_csv(folder / scenario / "eval" / "episodes.csv")
    return name, {int(r["seed"]): float(r["delay"]) for r in episodes if r["controller"] == name}


def paired_text(ours: dict[int, float], theirs: dict[int, float]) -> tuple[str, bool]:
    """'+1.2 [-0.3, +2.7]' of ours - theirs on common seeds, and whether the CI is below 0."""
    d = paired_differences(ours, theirs)
    return ci_text(d), d["ci95_high"] < 0


def compare(variants: list[tuple[str, Path]]) -> str:
    scenarios = sorted(
        {p.parent.parent.name for _, folder in variants for p in folder.glob("*/eval/episodes.csv")}
    )
    lines = [
        "| variant | city | seeds | selected validation delay | worst seed | gridlocked checks "
        "| best episode | eval delay | paired vs first, per seed | below best baseline |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scenario in scenarios:
        reference, baseline, named = None, None, set()
        for name, folder in variants:
            if name in named or not (folder / scenario / "eval" / "episodes.csv").is_file():
                continue
            seeds = seeds_of(folder, scenario)
            if not seeds:
                continue
            named.add(name)
            if reference is None:
                reference, baseline = seeds, best_baseline(folder, scenario)
            selected = [min(s["validation"]) for s in seeds.values()]
            checks = [c for s in seeds.values() for c in s["validation"]]
            locked = sum(c > GRIDLOCK_DELAY for c in checks)
            spread = f" ± {np.std(selected, ddof=1):.1f}" if len(selected) > 1 else ""
            diffs = [
                f"s{seed} {paired_text(s['eval'], reference[seed]['eval'])[0]}"
                for seed, s in sorted(seeds.items())
                if seeds is not reference and seed in reference
            ]
            below = "-"
            if baseline is not None:
                wins = sum(paired_text(s["eval"], baseline[1])[1] for s in seeds.values())
                below = f"{wins}/{len(seeds)} ({baseline[0]} {np.mean(list(baseline[1].values())):.1f})"
            lines.append(
                f"| {name} | {scenario} | {len(seeds)} | {np.mean(selected):.1f}{spread} | "
                f"{max(selected):.1f} | {locked}/{len(checks)} | "
                f"{np.mean([s['best_episode'] for s in seeds.values()]):.1f} | "
                f"{np.mean([np.mean(list(s['eval'].values())) for s in seeds.values()]):.1f} | "
                f"{'; '.join(diffs) or 'reference'} | {below} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("variants", nargs="+", help="NAME=FOLDER, the first one the reference")
    parser.add_argument("--out", type=Path, default=Path("results/compare_learners.md"))
    args = parser.parse_args(argv)
    variants = []
    for item in args.variants:
        name, sep, folder = item.partition("=")
        if not sep or not Path(folder).is_dir():
            parser.error(f"expected NAME=FOLDER with an existing benchmark output folder, got {item!r}")
        variants.append((name, Path(folder)))
    text = compare(variants)
    write_text(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
