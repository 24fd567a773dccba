"""``drca-gcs watch``: the fleet's telemetry as a terminal view (rich), one frame per refresh.

:func:`render` is pure (a FleetView and a time in, a rich renderable out), so a test renders one
frame to a string.
"""

from __future__ import annotations

import io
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


def _daemon(view: FleetView, now_s: float) -> Text:
    """Alive (its liveliness token is there), offline (it was, and went), or never found."""
    if view.daemon_alive:
        return Text("daemon alive", style="green")
    if view.daemon_seen:
        heard = _fmt(now_s - view.rx_s if math.isfinite(view.rx_s) else None, 0)
        return Text(f"daemon OFFLINE (last heard {heard} s ago; what follows is old)",
                    style="bold red")
    return Text("daemon: no token", style="bold red")


def _header(view: FleetView, now_s: float) -> Text:
    status = view.status or {}
    run = status.get("run") or {}
    mission = (status.get("mission") or {}).get("name", "?")
    state = ("completed" if run.get("completed") else f"ended: {run.get('failure')}") \
        if run.get("done") else "flying" if run.get("started") else "starting"
    if status and not view.daemon_alive:
        state = f"last known: {state}"
    text = Text(f"fleet {view.fleet}  ", style="bold")
    text.append_text(_daemon(view, now_s))
    text.append(f"  mission {mission}  {state if status else 'no status yet'}")
    margin = (status.get("metrics") or {}).get("min_margin_m")
    if margin is not None:
        text.append(f"  min separation - d_sep {margin:.2f} m",
                    style="red" if margin < 0 else "")
    return text


def vehicle_table(view: FleetView, now_s: float) -> Table:
    table = Table(expand=False)
    for name in ("id", "armed", "autopilot", "source", "age s", "rx age s", "mode", "conflict",
                 "alarm", "link", "battery", "speed m/s", "alt m"):
        table.add_column(name, justify="right")
    table.add_column("last message", justify="left", max_width=28, no_wrap=True)
    for sys_id, v in sorted(view.vehicles.items()):
        s, d = v.state or {}, v.drca or {}
        vel = s.get("vel_ned_m_s") or [None, None]
        speed = math.hypot(vel[0], vel[1]) if None not in vel[:2] else None
        pos = s.get("pos_ned_m") or [None, None, None]
        alt = -pos[2] if pos[2] is not None else None
        link = s.get("link", "?") if v.alive else f"{s.get('link', '?')} (no token)"
        conflict = Text("YES", style="bold red") if d.get("conflict") else Text("no")
        alarm = Text("ALARM", style="bold white on red") if s.get("alarm") else Text("no")
        stale = v.stale(now_s)
        rx = Text(("stale " if stale else "") + _fmt(v.rx_age_s(now_s), 1),
                  style="bold yellow" if stale else "")
        armed = "?" if "armed" not in s else "ARMED" if s["armed"] else "disarmed"
        text = (s.get("statustext") or {}).get("text", "")
        table.add_row(str(sys_id), armed, s.get("autopilot_mode") or "?", s.get("source", "?"),
                      _fmt(s.get("age_s")), rx, s.get("mode", "?"), conflict, alarm,
                      Text(link, style="" if v.alive else "yellow"), _battery(s), _fmt(speed),
                      _fmt(alt), text, style="dim" if stale else None)
    return table


def _battery(s: dict[str, Any]) -> str:
    pct, volt = s.get("battery_remaining_pct"), s.get("battery_voltage_v")
    parts = ([f"{pct:.0f} %"] if pct is not None else []) + \
        ([f"{volt:.1f} V"] if volt is not None else [])
    return " ".join(parts) or "–"


def _events(view: FleetView) -> Text:
    text = Text("recent events\n", style="bold")
    for ev in list(view.events)[-RECENT_EVENTS:]:
        who = ev.get("vehicle", ev.get("vehicles", ""))
        extra = f"  {ev['text']}" if "text" in ev else ""
        text.append(f"  t={_fmt(ev.get('t_s'))} s  {ev.get('kind')}  {who}{extra}\n")
    if not view.events:
        text.append("  (none yet)\n")
    return text


def render(view: FleetView, now_s: float) -> Group:
    """One frame: header, vehicle table, recent events."""
    return Group(_header(view, now_s), vehicle_table(view, now_s), _events(view))


def render_text(view: FleetView, now_s: float, width: int = 160) -> str:
    """One frame as plain text (tests, ``watch --once``)."""
    console = Console(width=width, record=True, file=io.StringIO(), color_system=None)
    console.print(render(view, now_s))
    return console.export_text()
