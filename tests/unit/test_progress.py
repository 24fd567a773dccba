"""Progress on stderr: what a person sees while waiting for vehicles and during a flight."""

from __future__ import annotations

import io
import math
from types import SimpleNamespace

import numpy as np
from rich.console import Console

from gcs.commands.progress import RunProgress, enabled, flight_status, flight_view


def _loop(started: bool, up: list[bool], fresh: list[bool] | None, sep: float = math.inf):
    links = [SimpleNamespace(link_up=lambda u=u: u) for u in up]
    snap = None if fresh is None else SimpleNamespace(fresh=np.array(fresh))
    out = SimpleNamespace(drca=SimpleNamespace(mode=np.array([0, 2])))
    return SimpleNamespace(
        ids=[1, 2], links=links, snapshot=snap, link_up=np.array(up),
        state=SimpleNamespace(started=started, t_s=12.34, lost={2} if not up[1] else set()),
        metrics=SimpleNamespace(min_separation_m=sep), phase=("goto", "hover"),
        last_output=out)


def test_waiting_names_the_vehicles_still_missing():
    assert flight_status(_loop(False, [True, False], None)) == \
        "waiting for vehicles: missing [2]"
    assert flight_status(_loop(False, [True, True], [True, False])) == \
        "waiting for vehicles: missing [2]"                    # heard, but not located yet
    assert "offboard and arm" in flight_status(_loop(False, [True, True], [True, True]))


def test_flying_shows_time_min_separation_and_each_vehicle():
    loop = _loop(True, [True, False], [True, True], sep=1.234)
    assert flight_status(loop) == "t   12.3 s   min separation so far 1.23 m"
    console = Console(file=io.StringIO(), width=80)
    console.print(flight_view(loop))
    lines = [line.split() for line in console.file.getvalue().splitlines()]
    assert ["1", "goto", "free", "up"] in lines and ["2", "hover", "maneuver", "lost"] in lines


def test_progress_is_off_without_a_terminal_or_with_quiet(capsys):
    assert not enabled(quiet=False)                     # pytest's stderr is not a terminal
    with RunProgress(3, "sweep", on=False) as progress:
        for k in range(3):
            progress.done(f"run {k}")
    out, err = capsys.readouterr()
    assert out == "" and err == ""
