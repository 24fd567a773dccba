"""Write how long ``make bench`` took into BENCHMARKS.md (section ``bench_time``).

    .venv/bin/python bench/elapsed.py --start EPOCH_S --write BENCHMARKS.md

``--start`` is the Unix time at which the bench target started (the Makefile passes it).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import write_section

BUDGET_S = 30 * 60


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--start", type=float, required=True, help="Unix time the bench started [s]")
    ap.add_argument("--write", type=Path, required=True)
    args = ap.parse_args()
    elapsed_s = time.time() - args.start
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    body = "\n".join([
        "## Time of `make bench`",
        "",
        f"The whole `make bench` (every table and figure above) took **{elapsed_s / 60:.1f} min** "
        f"({elapsed_s:.0f} s; budget {BUDGET_S // 60} min), finished "
        f"{time.strftime('%Y-%m-%d %H:%M %Z')}, on {os.cpu_count()} shared cores "
        f"(load average at the end {load}), Python {platform.python_version()}. "
        "Written by `bench/elapsed.py` at the end of the target.",
    ])
    write_section(args.write, "bench_time", body)
    print(f"make bench: {elapsed_s:.0f} s")
    if elapsed_s > BUDGET_S:
        print(f"warning: over the {BUDGET_S // 60} min budget", file=sys.stderr)


if __name__ == "__main__":
    main()
