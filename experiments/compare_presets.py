"""Side by side: two sweeps over training seeds (e.g. presets ``paper`` and ``robust``), with
the baselines and the paper's own numbers (Table IV, trained and tested on the same pattern).

    python experiments/compare_presets.py results/seeds_paper results/seeds_robust --out results/presets.md
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _read(path: Path) -> list[dict]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def compare(sweeps: list[Path]) -> str:
    from marl_tsc.replicate import PAPER_TABLE_IV

    lines = [
        "| scenario | controller | seeds | avg queue: mean over seeds [best, worst] | avg wait (s) | "
        "delay (s) | gridlocked seeds |",
        "|---|---|---|---|---|---|---|",
    ]
    baselines: dict[tuple[str, str], dict[str, float]] = {}
    for sweep in sweeps:
        name = "preset " + json.loads((sweep / "sweep.json").read_text())["preset"]
        seeds = {(r["scenario"], r["metric"]): r for r in _read(sweep / "over_seeds.csv")}
        for r in _read(sweep / "summary.csv"):  # baselines run at each sweep's own delta
            if not r["controller"].startswith("dqn_s"):
                key = (r["scenario"], f"{r['controller']} ({name})")
                baselines.setdefault(key, {})[r["metric"]] = float(r["mean"])
        for scenario in dict.fromkeys(s for s, _ in seeds):
            q, w, d = (seeds.get((scenario, m)) for m in ("avg_queue", "avg_wait", "delay"))
            lines.append(
                f"| {scenario} | DQN, {name} | {q['seeds']} | {float(q['mean']):.2f} "
                f"[{float(q['best']):.2f}, {float(q['worst']):.2f}] | {float(w['mean']):.2f} "
                f"[{float(w['best']):.2f}, {float(w['worst']):.2f}] | {float(d['mean']):.1f} | "
                f"{q['gridlocked']} |"
            )
    for (scenario, controller), metrics in sorted(baselines.items()):
        lines.append(
            f"| {scenario} | {controller} | - | {metrics['avg_queue']:.2f} | {metrics['avg_wait']:.2f} | "
            f"{metrics['delay']:.1f} | - |"
        )
    for scenario in dict.fromkeys(scenario for scenario, _ in baselines):
        pattern = scenario.rsplit("__", 1)[-1]
        if (pattern, pattern) in PAPER_TABLE_IV:
            queue, wait = PAPER_TABLE_IV[(pattern, pattern)]
            lines.append(f"| {scenario} | paper's DQN (Table IV) | - | {queue:.2f} | {wait:.2f} | - | - |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from marl_tsc.files import write_text

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep output folders")
    parser.add_argument("--out", type=Path, default=Path("results/presets.md"))
    args = parser.parse_args(argv)
    text = compare(args.sweeps)
    write_text(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
