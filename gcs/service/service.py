"""What the fleet service does on request: submit a run, abort it, hold, land, estop, status.

:class:`FleetService` runs in the event loop beside the :class:`ServiceLoop`; the Zenoh command
module (gcs/service/commands.py) has already checked each request's shape and calls these.
Every refusal is a :class:`Refused` with a one-line reason; nothing here raises into the loop.
"""

from __future__ import annotations

import logging
import secrets
from typing import Any

from gcs.app import MissionStartError, _arm_all, _check_failsafes, _check_starts
from gcs.checks import params_for_mission
from gcs.errors import GcsError
from gcs.io.mavlink.link import VehicleLink
from gcs.mission.model import Mission
from gcs.service.loop import ServiceLoop
from gcs.settings import Settings

log = logging.getLogger(__name__)


class Refused(GcsError):
    """A request the service will not carry out (one line: which vehicle or field, and why)."""


class FleetService:
    """Operations on the running fleet; see the module docstring."""

    def __init__(self, settings: Settings, loop: ServiceLoop) -> None:
        self.settings, self.loop = settings, loop
        self.links: list[VehicleLink] = loop.links
        self._index = {link.sys_id: i for i, link in enumerate(self.links)}

    @property
    def ids(self) -> list[int]:
        return list(self._index)

    # ---- fly -----------------------------------------------------------------------------
    def check_mission(self, mission: Mission) -> list[int]:
        """The fleet rows of the mission's vehicles if it can start now, else Refused."""
        loop, fleet = self.loop, self.loop.fleet
        params = params_for_mission(mission, None, base=self.settings.drca)
        if params != loop.params:
            raise Refused(f"mission {mission.name}: its param lines differ from the service's "
                          "[drca] (a service flies one parameter set)")
        missing = [s for s in mission.sys_ids if s not in self._index]
        if missing:
            raise Refused(f"mission {mission.name}: vehicle(s) {missing} are not configured "
                          f"(configured: {self.ids})")
        snap = loop.take_snapshot()
        rows = []
        for v in mission.vehicles:
            i, s = self._index[v.sys_id], v.sys_id
            if s in fleet.run_of or s in loop.pending:
                raise Refused(f"vehicle {s}: busy in run {fleet.run_of.get(s, '(arming)')}")
            if s in loop.landing or s in loop.taking_off or loop._busy[i]:
                raise Refused(f"vehicle {s}: busy (a command is being carried out)")
            if not loop.ready[i] or not self.links[i].link_up() or s in loop.state.lost:
                raise Refused(f"vehicle {s}: not connected or not ready")
            reason = self.links[i].autopilot.not_ready(self.links[i], False, 0.0)
            if reason is not None or not snap.fresh[i]:
                raise Refused(f"vehicle {s}: not ready: {reason or 'no fresh position'}")
            if v.start_alt_m == 0.0 and not loop.on_ground[i]:
                raise Refused(f"vehicle {s}: airborne, and mission {mission.name} starts it "
                              "on the ground (land it first)")
            rows.append(i)
        return rows

    async def submit(self, mission: Mission) -> str:
        """Check, arm and start ``mission``; returns its run id (Refused otherwise). Each
        vehicle must be at its start, as ``run`` checks it (one bad sample is no refusal)."""
        rows = self.check_mission(mission)
        links = [self.links[i] for i in rows]
        ids = set(mission.sys_ids)
        self.loop.pending |= ids
        try:
            await _check_starts(self.loop, mission, self.settings.fleet.start_tolerance_m, rows)
            await _check_failsafes(links, self.settings.failsafe)
            await _arm_all(links)
        except (MissionStartError, GcsError) as exc:
            raise Refused(str(exc).removeprefix("mission cannot start: ")) from exc
        finally:
            self.loop.pending -= ids
        run_id = f"{mission.name}-{secrets.token_hex(3)}"
        for s in ids:
            self.loop.estopped.discard(s)
        self.loop.fleet.start_run(run_id, mission)
        self.loop._event(self.loop.state.t_s, "run_started", run=run_id, mission=mission.name,
                         vehicles=sorted(ids))
        log.info("run %s: mission %s on %s", run_id, mission.name, sorted(ids))
        return run_id

    def abort(self, run_id: str) -> dict[str, Any]:
        if run_id not in self.loop.fleet.runs:
            raise Refused(f"run: {run_id!r} is not running "
                          f"(running: {sorted(self.loop.fleet.runs)})")
        return self.loop.end_run(run_id, "aborted by operator")

    # ---- vehicles ------------------------------------------------------------------------
    def _rows(self, sys_ids: list[int]) -> list[int]:
        """Rows of the named vehicles (empty: all); an unknown id is Refused."""
        unknown = [s for s in sys_ids if s not in self._index]
        if unknown:
            raise Refused(f"vehicles: {unknown} not configured (configured: {self.ids})")
        return [self._index[s] for s in sys_ids] if sys_ids else list(range(len(self.links)))

    def _leave_runs(self, rows: list[int], why: str) -> None:
        for i in rows:
            self.loop.fail_vehicle_run(self.ids[i], why)

    def hold(self, sys_ids: list[int]) -> list[int]:
        """Every named airborne vehicle holds its position from the next tick (its run, if
        any, fails); returns the vehicles that were airborne."""
        rows = self._rows(sys_ids)
        self._leave_runs(rows, "held by operator")
        held = []
        for i in rows:
            if not self.loop.on_ground[i]:
                self.loop.fleet.hold(i)
                held.append(self.ids[i])
                if self.ids[i] in self.loop.landing:     # on its own LAND: back to setpoints
                    self.loop.landing.discard(self.ids[i])
                    self.loop._enqueue(i, "offboard")
        self.loop._event(self.loop.state.t_s, "operator_hold", vehicles=held)
        return held

    def land(self, sys_ids: list[int]) -> list[int]:
        """Every named airborne vehicle descends where it is and is disarmed on the ground
        (an autopilot that lands by command gets NAV_LAND); returns those that were
        airborne."""
        rows = self._rows(sys_ids)
        self._leave_runs(rows, "landed by operator")
        landing = []
        for i in rows:
            if self.loop.on_ground[i]:
                continue
            self.loop.fleet.land(i)
            self.loop.flying.discard(self.ids[i])   # its autopilot may disarm it on touchdown
            if self.links[i].autopilot.land_by_command:
                self.loop._enqueue(i, "land_command")
                self.loop.landing.add(self.ids[i])
            landing.append(self.ids[i])
        self.loop._event(self.loop.state.t_s, "operator_land", vehicles=landing)
        return landing

    def estop(self, sys_ids: list[int]) -> list[int]:
        """Force-disarm the named vehicles now, in the air too (they fall)."""
        if not sys_ids:
            raise Refused("vehicles: estop names its vehicles (an empty list is refused)")
        rows = self._rows(sys_ids)
        self._leave_runs(rows, "emergency stop")
        for i in rows:
            self.loop._enqueue(i, "estop")
        self.loop._event(self.loop.state.t_s, "operator_estop", vehicles=list(sys_ids))
        return list(sys_ids)

    # ---- status --------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """The service part of the ``status`` reply (docs/telemetry.md)."""
        loop, fleet = self.loop, self.loop.fleet
        m = fleet.metrics
        return {
            "t_s": loop.state.t_s,
            "service": {
                "vehicles": {str(s): {"ready": bool(loop.ready[i]),
                                      "run": fleet.run_of.get(s),
                                      "mode": fleet.mode[i], "phase": loop.phase[i]}
                             for i, s in enumerate(self.ids)},
                "runs": {rid: {"mission": r.mission.name, "vehicles": r.sys_ids,
                               "t_s": round(r.t_s - r.t0_s, 3)}
                         for rid, r in fleet.runs.items()},
                "finished": list(loop.finished),
            },
            "metrics": {"collisions": m.collisions,
                        "min_separation_m": m.min_separation_m,
                        "min_margin_m": m.min_margin_m, "max_speed_m_s": fleet.max_speed_m_s},
            "stats": {"ticks": loop.stats.ticks, "overruns": loop.stats.overruns,
                      "max_tick_ms": loop.stats.max_tick_s * 1e3, **loop.stats.latency_ms()},
            "params": {"d_sep_m": loop.params.d_sep_m, "gamma_m": loop.params.gamma_m,
                       "s_max_m_s": loop.params.s_max_m_s, "rate_hz": loop.params.rate_hz},
        }

