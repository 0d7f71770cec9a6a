"""Bytes a command writes, its child processes included: run it, wait, read ``/proc/self/io``.

    python -m experiments.bytes_written -- marl-tsc benchmark --net grid2x2 --seeds 0 1 2 --out results/b

Linux adds a process's I/O counters to its parent's when the parent waits for it, so after the
command (and the workers it waited for) has ended, this process's counters hold theirs.
Prints ``write_bytes`` (what reached the block layer: the disk's share) and ``wchar`` (every
byte passed to write(), pipes and the page cache included), in GB, and the command's exit
status, which is also this script's.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path


def io_counters() -> dict[str, int]:
    """This process's ``/proc/self/io`` counters, waited-for children included."""
    lines = Path("/proc/self/io").read_text().splitlines()
    return {key: int(value) for key, value in (line.split(": ") for line in lines if line)}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:
        argv = argv[1:]
    if not argv:
        print("usage: python -m experiments.bytes_written -- COMMAND [ARG ...]", file=sys.stderr)
        return 2
    if not Path("/proc/self/io").is_file():
        print("error: /proc/self/io is not readable here (Linux only)", file=sys.stderr)
        return 2
    before, start = io_counters(), time.perf_counter()
    status = subprocess.run(argv).returncode
    after, wall = io_counters(), time.perf_counter() - start
    written = {key: (after[key] - before[key]) / 1e9 for key in ("write_bytes", "wchar")}
    print(
        f"bytes written: write_bytes {written['write_bytes']:.3f} GB, wchar {written['wchar']:.3f} GB, "
        f"wall {wall:.0f} s, exit status {status}"
    )
    return status


if __name__ == "__main__":
    raise SystemExit(main())
