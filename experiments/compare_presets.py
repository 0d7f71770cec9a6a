"""Side by side: two sweeps over training seeds (e.g. presets ``paper`` and ``robust``), with
the baselines and the paper's own numbers (Table IV, trained and tested on the same pattern).

    python -m experiments.compare_presets results/seeds_paper results/seeds_robust --out results/presets.md
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from marl_tsc.files import write_text
    from marl_tsc.paper_report import compare_sweeps

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep output folders")
    parser.add_argument("--out", type=Path, default=Path("results/presets.md"))
    args = parser.parse_args(argv)
    text = compare_sweeps(args.sweeps)
    write_text(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
