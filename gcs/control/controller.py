"""One mission on its own vehicles (``drca-gcs run``, ``drca-gcs sim --lockstep``).

A :class:`gcs.control.fleet.FleetController` over the mission's vehicles with the mission as its
only run: the same ``step(snapshot) -> TickOutput`` as ``serve``'s, so one on-ground rule (the
snapshot's ``on_ground``: the autopilot's landed state where it reports one, the model's ground
contact in simulation), one event set and one set of metrics for every kind of run. The daemon
builds the snapshot from mocap and MAVLink and carries the output out over the radio; the
simulation builds it from the vehicle model and integrates the output (docs/daemon.md, "One
controller").
"""

from __future__ import annotations

from gcs.control.fleet import FleetController, FleetRun
from gcs.control.tick import Avoider
from gcs.core import command, drca
from gcs.core.command import DrcaStep, RunPath
from gcs.core.params import DrcaParams
from gcs.mission.executor import NUMPY_KERNELS, ExecutorKernels
from gcs.mission.model import Mission

RUN_ID = "mission"
"""The id of a one-mission controller's run (in its events' ``run`` field)."""


class Controller(FleetController):
    """The fleet controller of one mission's vehicles, its run guided from :meth:`start`."""

    def __init__(self, mission: Mission, params: DrcaParams, *, command_path: str = "velocity",
                 avoid: Avoider | None = None, drca_step: DrcaStep = drca.step,
                 executor_kernels: ExecutorKernels = NUMPY_KERNELS,
                 run_path: RunPath = command.run_path) -> None:
        super().__init__([v.sys_id for v in mission.vehicles], params,
                         command_path=command_path, avoid=avoid, drca_step=drca_step,
                         executor_kernels=executor_kernels, run_path=run_path)
        self.mission = mission
        self.run: FleetRun = self.start_run(RUN_ID, mission, go=False, metrics=self.metrics)
        self.outcome = self.run.outcome
        """The run's: it is done when the mission is (the tick's ``done``)."""

    def start(self) -> None:
        """The mission is guided from the next tick (the vehicles are armed and ready)."""
        self.run.go = True
