"""Real ArduCopter SITL instances for tests/sitl: cold start, own directory, own system id.

Each instance boots at its own home (so its EKF origin and LOCAL_POSITION_NED frame are its own),
sends MAVLink to the daemon on ``--serial0`` (udpclient: the daemon listens, ``udpin:``) and to
the test on ``--serial1``, where :class:`TruthLink` reads the simulator's true state (SIM_STATE,
lat_int/lon_int) independently of the daemon. ``--speedup`` shortens the EKF warm-up only:
:meth:`ArduCopter.real_time` sets SIM_SPEEDUP 1 before anything flies.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil

from gcs.io.geo import fleet_ned_of
from gcs.io.ports import free_udp_port

REPO = Path(__file__).resolve().parents[2]
ARDUPILOT_SITL = Path(os.environ.get("ARDUPILOT_SITL",
                                     REPO.parent / "shared/tools/ardupilot/arducopter"))
TRUTH_SYSID = 250
MSG_SIM_STATE = 108


@dataclass
class Truth:
    """What the test itself saw of one vehicle (wall-clock seconds)."""

    t_s: list[float] = field(default_factory=list)
    geo: list[tuple[float, float, float]] = field(default_factory=list)
    armed_t_s: list[tuple[float, bool]] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    origin_set: threading.Event = field(default_factory=threading.Event)
    params: dict[str, float] = field(default_factory=dict)

    def ned_m(self, fleet_origin: tuple[float, float, float]) -> np.ndarray:
        """(T, 3) true positions in the fleet frame [m; NED]."""
        return np.array([fleet_ned_of(*g, fleet_origin) for g in self.geo]).reshape(-1, 3)

    @property
    def ever_armed(self) -> bool:
        return any(armed for _, armed in self.armed_t_s)

    @property
    def armed_now(self) -> bool:
        return bool(self.armed_t_s) and self.armed_t_s[-1][1]


class TruthLink:
    """The test's own MAVLink link to one SITL (its serial1), on a thread."""

    def __init__(self, port: int, sys_id: int) -> None:
        self.sys_id = sys_id
        self.truth = Truth()
        self.on_sim_state: Callable[[Any], None] | None = None
        """Called on the link's thread with every SIM_STATE (e.g. to make mocap of it)."""
        self._conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}",
                                                source_system=TRUTH_SYSID, dialect="ardupilotmega")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        conn, truth, asked = self._conn, self.truth, 0.0
        while not self._stop.is_set():
            msg = conn.recv_match(blocking=True, timeout=0.2)
            now = time.monotonic()
            if now - asked > 2.0 and conn.target_system:
                asked = now   # repeated: the interval is lost if the request was
                conn.mav.command_long_send(self.sys_id, 1, 511, 0, MSG_SIM_STATE, 20000,
                                           0, 0, 0, 0, 0)
            if msg is None or msg.get_srcSystem() != self.sys_id:
                continue
            kind = msg.get_type()
            if kind == "SIM_STATE":
                truth.t_s.append(now)
                truth.geo.append((msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt))
                if self.on_sim_state is not None:
                    self.on_sim_state(msg)
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & 128)
                if not truth.armed_t_s or truth.armed_t_s[-1][1] != armed:
                    truth.armed_t_s.append((now, armed))
            elif kind == "STATUSTEXT":
                truth.texts.append(msg.text)
                if "origin set" in msg.text:
                    truth.origin_set.set()
            elif kind == "PARAM_VALUE":
                truth.params[msg.param_id] = msg.param_value

    def set_param(self, name: str, value: float, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self._conn.mav.param_set_send(self.sys_id, 1, name.encode(), value,
                                          mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
            time.sleep(0.3)
            if self.truth.params.get(name) == value:
                return
        raise AssertionError(f"vehicle {self.sys_id}: {name} = {value} not confirmed")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._conn.close()


@dataclass
class ArduCopter:
    """One cold-started ArduCopter SITL."""

    proc: subprocess.Popen[bytes]
    link: TruthLink
    gcs_port: int

    def real_time(self) -> None:
        """Wait for the EKF origin (under speedup), then run at 1x from here on."""
        if not self.link.truth.origin_set.wait(60.0):
            raise AssertionError(f"vehicle {self.link.sys_id}: no EKF origin within 60 s; "
                                 f"texts {self.link.truth.texts[-5:]}")
        self.link.set_param("SIM_SPEEDUP", 1.0)


@contextlib.contextmanager
def arducopters(homes: list[tuple[float, float, float]], run_dir: Path,
                speedup: float = 10.0, first_sys_id: int = 1,
                extra_defaults: tuple[str, ...] = (),
                ports: list[list[str]] | None = None) -> Iterator[list[ArduCopter]]:
    """Instance k (system id first_sys_id + k) booted at homes[k] (lat, lon, alt AMSL).

    ports[k]: instance k's MAVLink ports towards the daemon, e.g. ``["--serial0", "tcp:5770"]``
    (SITL's own TCP server) or ``["--serial2", "udpclient:127.0.0.1:P"]``; default its serial0
    sends to ``gcs_port`` (the daemon's ``udpin:``). serial1 is always the test's truth link.
    """
    if not ARDUPILOT_SITL.is_file():
        raise AssertionError(f"ARDUPILOT_SITL={ARDUPILOT_SITL}: no such binary")
    defaults = ARDUPILOT_SITL.parent / "copter.parm"
    started: list[ArduCopter] = []
    try:
        for k, (lat, lon, alt) in enumerate(homes):
            sys_id = first_sys_id + k
            cwd = run_dir / f"ap{sys_id}"
            cwd.mkdir(parents=True)
            (cwd / "sysid.parm").write_text(f"MAV_SYSID {sys_id}\n")
            gcs_port, truth_port = free_udp_port(), free_udp_port()
            link = TruthLink(truth_port, sys_id)
            with (cwd / "stdout.txt").open("wb") as out:   # the child keeps its own copy
                proc = subprocess.Popen(
                    [str(ARDUPILOT_SITL), "--model", "+", "--speedup", f"{speedup:g}",
                     "--defaults", ",".join([str(defaults), *extra_defaults, "sysid.parm"]),
                     f"-I{k}",
                     "--home", f"{lat:.8f},{lon:.8f},{alt:.2f},0",
                     *(ports[k] if ports else ["--serial0", f"udpclient:127.0.0.1:{gcs_port}"]),
                     "--serial1", f"udpclient:127.0.0.1:{truth_port}", "-w"],
                    cwd=cwd, stdout=out, stderr=subprocess.STDOUT)
            started.append(ArduCopter(proc, link, gcs_port))
        yield started
    finally:
        for ap in started:
            ap.proc.terminate()
        for ap in started:
            try:
                ap.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                ap.proc.kill()
                ap.proc.wait()
            ap.link.close()
