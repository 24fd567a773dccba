"""Real PX4 SITL (SIH) instances for tests/sitl: cold start, own run directory, own home.

Instance N's GCS link is UDP 18570+N (the daemon's ``udpout:``); the test reads the simulator's
true state (HIL_STATE_QUATERNION) on its SIH link, which PX4 sends to 19410+N. Instance numbers
are picked free at run time (one PX4 per number per machine); MAV_SYS_ID is set per vehicle.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from tests.sitl.ardupilot import REPO, TRUTH_SYSID, Truth

#: PX4 on external vision only (its README, "Mocap instead of GPS"): no GPS, no magnetometer, no
#: baro height; EKF2 fuses vision position and yaw.
EV_ONLY = {"SENS_EN_GPSSIM": 0, "SYS_HAS_GPS": 0, "EKF2_GPS_CTRL": 0, "SENS_EN_MAGSIM": 0,
           "SYS_HAS_MAG": 0, "EKF2_MAG_TYPE": 5, "EKF2_EV_CTRL": 11, "EKF2_HGT_REF": 3,
           "EKF2_BARO_CTRL": 0, "EKF2_EV_DELAY": 0}
PX4_SITL = Path(os.environ.get("PX4_SITL", REPO.parent / "shared/tools/px4/run.sh"))
MSG_HIL_STATE_QUATERNION = 115


def _free_instance(used: set[int]) -> int:
    for n in range(20, 200):
        if n in used:
            continue
        try:
            for port in (18570 + n, 19410 + n, 19450 + n, 14580 + n, 14540 + n):
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
                    sock.bind(("127.0.0.1", port))
        except OSError:
            continue
        if not Path(f"/tmp/px4_lock-{n}").exists():
            return n
    raise OSError("no free PX4 instance number")


class SihTruth:
    """The test's own link to one instance's SIH port: true state and armed flag."""

    def __init__(self, port: int, sys_id: int) -> None:
        self.sys_id, self.truth = sys_id, Truth()
        self.on_state: Callable[[Any], None] | None = None
        """Called on the link's thread with every HIL_STATE_QUATERNION (e.g. to make mocap)."""
        self._conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}",
                                                source_system=TRUTH_SYSID)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        conn, truth, asked = self._conn, self.truth, 0.0
        while not self._stop.is_set():
            msg = conn.recv_match(blocking=True, timeout=0.2)
            now = time.monotonic()
            if now - asked > 2.0 and conn.target_system:
                asked = now
                conn.mav.command_long_send(conn.target_system, 1, 511, 0,
                                           MSG_HIL_STATE_QUATERNION, 20000, 0, 0, 0, 0, 0)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "HIL_STATE_QUATERNION":
                truth.t_s.append(now)
                truth.geo.append((msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3))
                if self.on_state is not None:
                    self.on_state(msg)
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & 128)
                if not truth.armed_t_s or truth.armed_t_s[-1][1] != armed:
                    truth.armed_t_s.append((now, armed))
            elif kind == "STATUSTEXT":
                truth.texts.append(msg.text)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._conn.close()


@dataclass
class Px4:
    proc: subprocess.Popen[bytes]
    link: SihTruth
    instance: int

    @property
    def endpoint(self) -> str:
        return f"udpout:127.0.0.1:{18570 + self.instance}"


def px4_package(run_dir: Path) -> Path:
    """run.sh of a PX4 package whose ``bin/px4-*`` module links work.

    PX4 runs its modules as ``bin/px4-<module>`` links to ``bin/px4``; a copy that turned the
    links into small files (../shared/tools/px4 here) fails with "px4-param: Permission denied".
    Then the package is rebuilt under ``run_dir`` from links to the original.
    """
    bin_dir = PX4_SITL.parent / "bin"
    if (bin_dir / "px4-commander").is_symlink():
        return PX4_SITL
    pkg = run_dir / "px4-package"
    (pkg / "bin").mkdir(parents=True, exist_ok=True)
    for item in bin_dir.iterdir():
        target = item if item.name in ("px4", "px4-alias.sh") else Path("px4")
        (pkg / "bin" / item.name).symlink_to(target)
    (pkg / "etc").symlink_to(PX4_SITL.parent / "etc")
    shutil.copy(PX4_SITL, pkg / "run.sh")
    return pkg / "run.sh"


@contextlib.contextmanager
def px4s(homes: list[tuple[float, float, float]], run_dir: Path,
         params: dict[str, float] | None = None) -> Iterator[list[Px4]]:
    """Vehicle k (system id k + 1) booted at homes[k]; ``params`` as PX4_PARAM_* for all."""
    if not PX4_SITL.is_file():
        raise AssertionError(f"PX4_SITL={PX4_SITL}: no such file")
    started: list[Px4] = []
    used: set[int] = set()
    run_sh = px4_package(run_dir)
    try:
        for k, (lat, lon, alt) in enumerate(homes):
            n = _free_instance(used)
            used.add(n)
            env = {**os.environ, "PX4_RUN_DIR": str(run_dir), "PX4_PARAM_SDLOG_MODE": "-1",
                   "PX4_PARAM_MAV_SYS_ID": str(k + 1)}
            env.update({f"PX4_PARAM_{name}": f"{value:g}"
                        for name, value in (params or {}).items()})
            link = SihTruth(19410 + n, k + 1)
            with (run_dir / f"px4-{n}.txt").open("wb") as out:
                proc = subprocess.Popen([str(run_sh), str(n), f"{lat:.8f}", f"{lon:.8f}",
                                         f"{alt:.2f}"], env=env, cwd=run_dir, stdout=out,
                                        stderr=subprocess.STDOUT, start_new_session=True)
            started.append(Px4(proc, link, n))
        yield started
    finally:
        for p in started:
            p.proc.terminate()
        for p in started:
            try:
                p.proc.wait(10.0)
            except subprocess.TimeoutExpired:
                p.proc.kill()
                p.proc.wait()
            p.link.close()
