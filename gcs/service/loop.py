"""The fleet service's control loop: the daemon's ControlLoop over every configured vehicle.

:class:`ServiceLoop` is :class:`gcs.daemon.ControlLoop` (snapshot and fusion, the 50 Hz tick,
setpoints, autopilot watching, per-vehicle command workers) with the fleet controller
(gcs.control.fleet) in place of the one-mission controller, and the rules of a service that
never ends (docs/daemon.md, "The fleet service"):

* a run ends on its own (its summary goes to ``run_sinks``); the loop goes on;
* a lost link abandons the vehicle in its run; when the link comes back the vehicle rejoins
  holding, outside any run (OFFBOARD again if it is airborne and armed);
* an autopilot's own disarm or mode change, or a refused command, fails the vehicle's run only.
"""

from __future__ import annotations

import asyncio
import collections
import logging
from collections.abc import Callable
from typing import Any

import numpy as np

from gcs.clock import Clock
from gcs.control.fleet import FleetController, FleetRun
from gcs.core.params import DrcaParams
from gcs.daemon import ControlLoop
from gcs.errors import GcsError
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mocap import MocapTracker
from gcs.kernels import drca_step_for, executor_kernels_for, run_path_for
from gcs.log.background import BackgroundFlightLog
from gcs.settings import Settings

log = logging.getLogger(__name__)

#: Finished runs' summaries kept for ``status`` (oldest dropped first).
FINISHED_RUNS_KEPT = 20
#: A rejoining vehicle gets setpoints this long before each OFFBOARD request, this many times.
REJOIN_STREAM_S, REJOIN_TRIES = 0.5, 5
#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in flight (PX4 and ArduPilot).
FORCE_DISARM = 21196.0

RunSink = Callable[[str, dict[str, Any]], None]


class ServiceLoop(ControlLoop):
    """The control loop of ``drca-gcs serve``; see the module docstring."""

    def __init__(self, settings: Settings, params: DrcaParams, links: list[VehicleLink],
                 tracker: MocapTracker | None, clock: Clock,
                 writer: BackgroundFlightLog | None, log_path: str = "") -> None:
        fleet = FleetController([link.sys_id for link in links], params,
                                command_path=settings.command_path,
                                drca_step=drca_step_for(params),
                                executor_kernels=executor_kernels_for(params),
                                run_path=run_path_for(params))
        super().__init__(settings, params, None, links, tracker, clock, writer,
                         controller=fleet)
        self.fleet = fleet
        self.state.started = True
        self.frame_known[:] = False            # set per vehicle as it connects
        self.ready = np.zeros(len(links), bool)
        """(N,) connected: heartbeat, streams, ready to arm once, frame known."""
        self.pending: set[int] = set()
        """Vehicles of a run being armed (not yet in the controller)."""
        self.estopped: set[int] = set()
        self.finished: collections.deque[dict[str, Any]] = collections.deque(
            maxlen=FINISHED_RUNS_KEPT)
        self.run_sinks: list[RunSink] = []
        """Called with (run id, summary) when a run ends."""
        self.log_path = log_path
        self._was_up = np.zeros(len(links), bool)     # a vehicle not heard yet is not "lost"

    # ---- rules of the service ------------------------------------------------------------
    def _excluded(self) -> np.ndarray:
        excluded = (self.state.lost | self.state.alarms | self.landing | self.taking_off
                    | self.estopped)
        return np.isin(self.ids, list(excluded)) if excluded else np.zeros(len(self.ids), bool)

    def _check_done(self) -> None:
        for sys_id in list(self.landing):     # landed on its own command, and disarmed
            i = self.ids.index(sys_id)
            if self.on_ground[i] and not self.links[i].telemetry.armed:
                self.landing.discard(sys_id)
                # ArduPilot cannot arm in LAND (its pre-arm bit is off there): back to GUIDED,
                # so that the next run finds it ready
                self._enqueue(i, "offboard")
        for sys_id in list(self.estopped):    # disarmed and down: it may fly a run again
            i = self.ids.index(sys_id)
            if self.on_ground[i] and not self.links[i].telemetry.armed:
                self.estopped.discard(sys_id)
        for run in list(self.fleet.runs.values()):
            if not run.outcome.done:
                continue
            idle = not any(self._busy[r] or not self._vehicle_queues[r].empty()
                           for r in run.rows)
            if run.outcome.failure is None and not idle:
                continue                 # the last disarm is still being carried out
            self.end_run(run.run_id, None)

    def end_run(self, run_id: str, failure: str | None) -> dict[str, Any]:
        """Finish a run now (``failure``: why, when ended from outside); returns its summary."""
        run = self.fleet.finish_run(run_id, failure)
        summary = run_summary(run, self.log_path)
        self.finished.append(summary)
        self._event(self.state.t_s, "run_finished", run=run_id, completed=summary["completed"],
                    failure=summary["failed"])
        log.info("run %s (%s) finished: completed %s, failure %s", run_id, run.mission.name,
                 summary["completed"], summary["failed"])
        for sink in self.run_sinks:
            sink(run_id, summary)
        return summary

    def fail_vehicle_run(self, sys_id: int, reason: str) -> None:
        """The run the vehicle is in (if any) fails; all of its vehicles hold."""
        run_id = self.fleet.run_of.get(sys_id)
        if run_id is not None:
            prefix = f"vehicle {sys_id}: "
            self.end_run(run_id, reason if reason.startswith(prefix) else prefix + reason)

    def command_failed(self, index: int, error: str) -> None:
        self.fail_vehicle_run(self.ids[index], error)

    def _autopilot_failed(self, t_s: float, i: int, kind: str, what: str) -> None:
        sys_id = self.ids[i]
        self.flying.discard(sys_id)
        self._event(t_s, kind, vehicle=sys_id, error=f"vehicle {sys_id}: {what}")
        log.error("vehicle %d: %s", sys_id, what)
        self.fail_vehicle_run(sys_id, what)

    def _watch_links(self, t_s: float) -> None:
        up = self.link_up
        for i in np.flatnonzero(self._was_up & ~up):
            sys_id = self.ids[i]
            self.state.lost.add(sys_id)
            self.flying.discard(sys_id)   # what its autopilot does meanwhile is its own
            self._event(t_s, "link_lost", vehicle=sys_id, run=self.fleet.run_of.get(sys_id))
            log.warning("vehicle %d: link lost (no heartbeat for %.1f s)", sys_id,
                        self.settings.link_timeout_s)
            self.fleet.abandon(sys_id, "link lost")
        for i in np.flatnonzero(~self._was_up & up):
            sys_id = self.ids[i]
            self._event(t_s, "link_regained", vehicle=sys_id)
            if sys_id in self.state.lost:
                self.fleet.hold(int(i))
                self._enqueue(int(i), "rejoin")
        self._was_up = up

    async def carry_out(self, index: int, action: str) -> None:
        link, sys_id = self.links[index], self.ids[index]
        if action == "rejoin":
            await self._rejoin(index)
        elif action == "estop":
            self.flying.discard(sys_id)
            await link.command(_ARM_DISARM, 0.0, FORCE_DISARM)
        elif action == "land_command":
            await link.land()
        elif action == "offboard":
            await link.set_offboard()
        else:
            await super().carry_out(index, action)

    async def _rejoin(self, index: int) -> None:
        """Holding, outside any run: setpoints resume (hold where it is), then OFFBOARD again
        if it flies (its autopilot's failsafe took it over while the link was down; PX4 takes
        OFFBOARD only once setpoints stream, so it is retried)."""
        link, sys_id = self.links[index], self.ids[index]
        self.state.lost.discard(sys_id)
        if link.telemetry.armed and not self.on_ground[index]:
            for attempt in range(REJOIN_TRIES):
                await asyncio.sleep(REJOIN_STREAM_S)
                try:
                    await link.set_offboard()
                    break
                except GcsError:
                    if attempt == REJOIN_TRIES - 1:
                        raise
            self._start_flying(index)
        self._event(self.state.t_s, "rejoined", vehicle=sys_id, armed=link.telemetry.armed)
        log.warning("vehicle %d: rejoined, holding", sys_id)

    def _enqueue(self, index: int, action: str) -> None:
        if action == "estop":
            self.estopped.add(self.ids[index])
        super()._enqueue(index, action)


_ARM_DISARM = 400   # MAV_CMD_COMPONENT_ARM_DISARM


def run_summary(run: FleetRun, log_path: str) -> dict[str, Any]:
    """The summary of one run: the keys of ``drca-gcs run``'s summary that apply (docs/cli.md),
    with ``run``; metrics over the whole fleet while it ran."""
    m, outcome = run.metrics, run.outcome
    finite = np.isfinite(m.min_separation_m)
    return {
        "run": run.run_id, "mission": run.mission.name, "vehicles": len(run.rows),
        "sys_ids": run.sys_ids, "duration_s": round(run.t_s - run.t0_s, 3),
        "completed": bool(outcome.completed), "collisions": m.collisions,
        "min_separation_m": m.min_separation_m if finite else None,
        "min_margin_m": m.min_margin_m if finite else None,
        "conflict_reentries": m.conflict_reentries, "max_speed_m_s": run.max_speed_m_s,
        "log": log_path, "failed": outcome.failure,
        "abandoned": {str(k): v for k, v in outcome.abandoned.items()},
    }
