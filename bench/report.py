"""Write one benchmark's section into BENCHMARKS.md between its own markers.

The implementation lives in gcs/studies/report.py so that the installed ``drca-gcs`` commands
can use it too; this module keeps the bench scripts' import path.
"""

import argparse
import signal
from pathlib import Path

from gcs.studies.report import HEADER, write_section

__all__ = ["HEADER", "publish", "sizes_and_write", "stop_children_on_sigterm", "write_section"]


def sizes_and_write(doc: str, default_sizes: str) -> tuple[list[int], Path | None]:
    """The command line of a bench that times fleet sizes: ``--sizes`` (comma-separated) and
    ``--write`` (the markdown file whose section to update)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--sizes", default=default_sizes)
    ap.add_argument("--write", type=Path, help="update this markdown file's section")
    args = ap.parse_args()
    return [int(s) for s in args.sizes.split(",")], args.write


def publish(report: str, write: Path | None, section: str) -> None:
    """Print the report and, with ``write``, put it into that file's section."""
    print(report)
    if write:
        write_section(write, section, report)


def stop_children_on_sigterm() -> None:
    """SIGTERM (``kill``, ``timeout``) raises KeyboardInterrupt, as Ctrl-C does, so that
    ``asyncio.run`` cancels the bench and its ``finally`` blocks stop the sitl-mock it started;
    SIGTERM's default action skipped them and left sitl-mock running."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)
