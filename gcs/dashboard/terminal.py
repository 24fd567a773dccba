"""``drca-gcs watch``: the fleet's telemetry as a terminal view (rich), one frame per refresh.

:func:`render` is pure (a FleetView and a time in, a rich renderable out), so a test renders one
frame to a string.
"""

from __future__ import annotations

import math
from typing import Any

from rich.console import Console, Group
from rich.table import Table
from rich.text import Text

from gcs.io.telemetry_client import FleetView

#: Events shown under the table.
RECENT_EVENTS = 8


def _fmt(x: Any, digits: int = 2) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) \
        else f"{x:.{digits}f}"


def _header(view: FleetView) -> Text:
    status = view.status or {}
    run = status.get("run") or {}
    mission = (status.get("mission") or {}).get("name", "?")
    state = ("completed" if run.get("completed") else f"ended: {run.get('failure')}") \
        if run.get("done") else "flying" if run.get("started") else "starting"
    text = Text(f"fleet {view.fleet}  ", style="bold")
    text.append("daemon alive" if view.daemon_alive else "daemon: no token",
                style="green" if view.daemon_alive else "bold red")
    text.append(f"  mission {mission}  {state if status else 'no status yet'}")
    margin = (status.get("metrics") or {}).get("min_margin_m")
    if margin is not None:
        text.append(f"  min separation - d_sep {margin:.2f} m",
                    style="red" if margin < 0 else "")
    return text


def vehicle_table(view: FleetView, now_s: float) -> Table:
    table = Table(expand=False)
    for name in ("id", "source", "age s", "rx age s", "mode", "conflict", "link", "speed m/s",
                 "alt m"):
        table.add_column(name, justify="right")
    for sys_id, v in sorted(view.vehicles.items()):
        s, d = v.state or {}, v.drca or {}
        vel = s.get("vel_ned_m_s") or [None, None]
        speed = math.hypot(vel[0], vel[1]) if None not in vel[:2] else None
        pos = s.get("pos_ned_m") or [None, None, None]
        alt = -pos[2] if pos[2] is not None else None
        link = s.get("link", "?") if v.alive else f"{s.get('link', '?')} (no token)"
        conflict = Text("YES", style="bold red") if d.get("conflict") else Text("no")
        table.add_row(str(sys_id), s.get("source", "?"), _fmt(s.get("age_s")),
                      _fmt(now_s - v.rx_s if math.isfinite(v.rx_s) else None, 1),
                      s.get("mode", "?"), conflict,
                      Text(link, style="" if v.alive else "yellow"), _fmt(speed), _fmt(alt))
    return table


def _events(view: FleetView) -> Text:
    text = Text("recent events\n", style="bold")
    for ev in list(view.events)[-RECENT_EVENTS:]:
        who = ev.get("vehicle", ev.get("vehicles", ""))
        text.append(f"  t={_fmt(ev.get('t_s'))} s  {ev.get('kind')}  {who}\n")
    if not view.events:
        text.append("  (none yet)\n")
    return text


def render(view: FleetView, now_s: float) -> Group:
    """One frame: header, vehicle table, recent events."""
    return Group(_header(view), vehicle_table(view, now_s), _events(view))


def render_text(view: FleetView, now_s: float, width: int = 110) -> str:
    """One frame as plain text (tests, ``watch --once``)."""
    console = Console(width=width, record=True, file=_Null(), color_system=None)
    console.print(render(view, now_s))
    return console.export_text()


class _Null:
    def write(self, _text: str) -> int:
        return 0

    def flush(self) -> None:
        pass
