"""Write one benchmark's section into BENCHMARKS.md between its own markers.

Shared by bench/*.py and the study commands (``drca-gcs compare/sweep --write``), which run from
the installed console script where the repository's ``bench`` package is not importable.
"""

from __future__ import annotations

import re
from pathlib import Path

HEADER = ("# Benchmarks\n\nEvery section is written by the command it names; do not edit by hand. "
          "Machine: 2 shared, noisy cores; medians of repeated runs, side by side in one run.\n")


def write_section(path: str | Path, name: str, body: str) -> None:
    """Replace (or append) the section ``name`` of the markdown file at ``path``."""
    path = Path(path)
    text = path.read_text() if path.exists() else HEADER
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    block = f"{start}\n{body.rstrip()}\n{end}"
    pattern = re.compile(re.escape(start) + r".*?" + re.escape(end), re.S)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else \
        text.rstrip() + "\n\n" + block + "\n"
    path.write_text(text)
