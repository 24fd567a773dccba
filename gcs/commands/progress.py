"""Progress on stderr for long commands (rich); off when stderr is not a terminal or ``--quiet``.

* :class:`RunProgress`: a counted batch (compare, sweep): count, elapsed, time remaining, and one
  line per finished run above the bar.
* :func:`watch_flight`: the networked flight: who is still missing while waiting for vehicles,
  then the phase and DRCA mode per vehicle and the smallest separation so far.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import sys
from collections.abc import AsyncIterator, Callable
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from gcs.core.drca import MODE_NAMES

REFRESH_S = 0.25


def enabled(quiet: bool) -> bool:
    """Progress is shown only to a person: stderr is a terminal and no ``--quiet``."""
    return not quiet and sys.stderr.isatty()


class RunProgress:
    """``with RunProgress(total, "compare", on) as p: ... p.done(line)`` once per finished run."""

    def __init__(self, total: int, label: str, on: bool) -> None:
        self.on = on
        self._progress = Progress(TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(),
                                  TextColumn("elapsed"), TimeElapsedColumn(),
                                  TextColumn("left"), TimeRemainingColumn(),
                                  console=Console(stderr=True), transient=True, disable=not on)
        self._task = self._progress.add_task(label, total=total)

    def __enter__(self) -> RunProgress:
        self._progress.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.__exit__(None, None, None)

    def done(self, line: str) -> None:
        """One run finished: advance the count and print its line above the bar."""
        if self.on:
            self._progress.console.print(line, highlight=False)
        self._progress.advance(self._task)

    @property
    def callback(self) -> Callable[[str], None]:
        return self.done


def flight_status(loop: Any) -> str:
    """One line: who is still missing while waiting, else loop time and min separation."""
    if not loop.state.started:
        snap = loop.snapshot
        fresh = snap.fresh if snap is not None else [True] * len(loop.ids)
        missing = [i for i, link, f in zip(loop.ids, loop.links, fresh, strict=True)
                   if not (link.link_up() and f)]
        return f"waiting for vehicles: missing {missing}" if missing else \
            "every vehicle heard: offboard and arm"
    sep = loop.metrics.min_separation_m
    return (f"t {loop.state.t_s:6.1f} s   min separation so far "
            + (f"{sep:.2f} m" if math.isfinite(sep) else "- (fewer than two airborne)"))


def flight_view(loop: Any) -> Group:
    """The status line and, once flying, phase, DRCA mode and link per vehicle."""
    status = Text(flight_status(loop), style="bold")
    if not loop.state.started:
        return Group(status)
    table = Table(box=None, pad_edge=False)
    for name in ("vehicle", "phase", "mode", "link"):
        table.add_column(name)
    out = loop.last_output
    modes = [MODE_NAMES[m] for m in out.drca.mode] if out is not None else ["-"] * len(loop.ids)
    for i, sys_id in enumerate(loop.ids):
        link = ("lost" if sys_id in loop.state.lost else "up" if loop.link_up[i] else "down")
        table.add_row(str(sys_id), loop.phase[i], modes[i], link)
    return Group(status, table)


@contextlib.asynccontextmanager
async def watch_flight(on: bool) -> AsyncIterator[Callable[[Any], None]]:
    """Yields ``on_loop`` for run_daemon; while inside, redraws the flight on stderr."""
    holder: list[Any] = []
    if not on:
        yield holder.append
        return
    live = Live(Text("starting: opening the links"),
                console=Console(stderr=True), transient=True, auto_refresh=False)

    async def redraw() -> None:
        while True:
            if holder:
                live.update(flight_view(holder[0]), refresh=True)
            await asyncio.sleep(REFRESH_S)

    with live:
        task = asyncio.create_task(redraw())
        try:
            yield holder.append
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
