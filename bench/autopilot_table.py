"""One probe for the PX4 behaviour table of docs/autopilots.md, run against any MAVLink endpoint.

The probe cold-starts the target itself (times are from its process start), talks to it over its
GCS link with pymavlink as a ground station would (HEARTBEAT 1 Hz, sysid 255) and measures, on
one flight, every row of the table: start-up (first HEARTBEAT, LOCAL_POSITION_NED,
GPS_GLOBAL_ORIGIN, STANDBY, the SYS_STATUS pre-arm bit), the default streams (5 s, nothing
requested), GPS_GLOBAL_ORIGIN (streamed? REQUEST_MESSAGE answered?), parameters (count, MAVLink
types, PX4's bytewise integers), local z on the ground, OFFBOARD from the ground (setpoints
first, then mode, then arm; climb at vz = -1 to 2 m), a 1 m/s north velocity step (dead time,
t63, peak acceleration, where it settles), the offboard-loss action (setpoints stop), back to
OFFBOARD at 2 m, MAV_CMD_NAV_LAND, ON_GROUND, non-forced GCS disarm tried every 0.3 s from
touchdown, status texts. Everything comes from what the vehicle reports (its estimate): the same
method on both targets. Touchdown is the first sample after the land command within 0.05 m of
where z comes to rest; the land rows are also timed from the command, which needs no truth.

    python bench/autopilot_table.py --target px4-sitl --out /tmp/real.json   # PX4_SITL=run.sh
    python bench/autopilot_table.py --target mock --out /tmp/mock.json   # sitl-mock, px4
    python bench/autopilot_table.py --compare /tmp/real.json /tmp/mock.json   # markdown table
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench.report import stop_children_on_sigterm
from gcs.io.ports import free_udp_ports

PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
VEL_ONLY = 3527   # SET_POSITION_TARGET_LOCAL_NED type_mask: velocity only (the README's probe)
PX4_MODES = {(6, 0): "OFFBOARD", (4, 3): "AUTO.LOITER", (4, 5): "AUTO.RTL", (4, 6): "AUTO.LAND",
             (4, 2): "AUTO.TAKEOFF", (3, 0): "POSCTL", (2, 0): "ALTCTL"}


def mode_name(custom_mode: int) -> str:
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    return PX4_MODES.get((main, sub if main == 4 else 0), f"{main}.{sub}")


class Probe:
    """A GCS link on a thread: every message kept with its time since the target's start [s]."""

    def __init__(self, endpoint: str, t0: float) -> None:
        self.t0, self.lock = t0, threading.Lock()
        self.conn = mavutil.mavlink_connection(endpoint, source_system=255, source_component=190)
        self.log: list[tuple[float, Any]] = []
        self.vel_ned_m_s: tuple[float, float, float] | None = None   # streamed setpoint
        self.last_setpoint_s = -1.0
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=f, daemon=True) for f in (self._rx, self._tx)]
        for th in self._threads:
            th.start()

    def now(self) -> float:
        return time.monotonic() - self.t0

    def send(self, fn: str, *args: Any) -> None:
        with self.lock:
            getattr(self.conn.mav, fn)(*args)

    def _rx(self) -> None:
        while not self._stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is not None and msg.get_type() != "BAD_DATA" and msg.get_srcSystem() != 255:
                self.log.append((self.now(), msg))

    def _tx(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            if self.now() >= next_hb:
                next_hb = self.now() + 1.0
                self.send("heartbeat_send", mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.vel_ned_m_s is not None:
                self.send("set_position_target_local_ned_send", 0, 1, 1,
                          mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, 0, 0, 0, *self.vel_ned_m_s,
                          0, 0, 0, 0, 0)
                self.last_setpoint_s = self.now()
            time.sleep(0.05)                                  # 20 Hz, as the README's probe

    def msgs(self, kind: str, since: float = 0.0) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in list(self.log) if t >= since and m.get_type() == kind]

    def latest(self, kind: str) -> Any:
        found = self.msgs(kind, self.now() - 2.0)
        return found[-1][1] if found else None

    def wait(self, cond: Any, timeout_s: float) -> float | None:
        end = self.now() + timeout_s
        while self.now() < end:
            if cond():
                return self.now()
            time.sleep(0.02)
        return None

    def command(self, cmd: int, *params: float, timeout_s: float = 1.5) -> str:
        since = self.now()
        self.send("command_long_send", 1, 1, cmd, 0, *(list(params) + [0.0] * 7)[:7])
        got = self.wait(lambda: any(m.command == cmd for _, m in self.msgs("COMMAND_ACK", since)),
                        timeout_s)
        if got is None:
            return "no ACK"
        result = next(m.result for _, m in self.msgs("COMMAND_ACK", since) if m.command == cmd)
        return str(mav.enums["MAV_RESULT"][result].name.removeprefix("MAV_RESULT_"))

    def close(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(1.0)
        self.conn.close()


def first(p: Probe, kind: str, cond: Any = None) -> float | None:
    return next((t for t, m in p.msgs(kind) if cond is None or cond(m)), None)


def startup(p: Probe) -> dict[str, Any]:
    ready = p.wait(lambda: any(m.onboard_control_sensors_health & PREARM
                               for _, m in p.msgs("SYS_STATUS")), 60.0)
    return {"first_heartbeat_s": first(p, "HEARTBEAT"),
            "first_local_position_s": first(p, "LOCAL_POSITION_NED"),
            "first_origin_s": first(p, "GPS_GLOBAL_ORIGIN"),
            "standby_s": first(p, "HEARTBEAT", lambda m: m.system_status >= mav.MAV_STATE_STANDBY),
            "ready_s": ready}


def streams(p: Probe, window_s: float = 5.0) -> dict[str, float]:
    t = p.now()
    time.sleep(window_s)
    kinds = [m.get_type() for s, m in list(p.log) if s >= t]
    return {k: round(kinds.count(k) / window_s, 1) for k in sorted(set(kinds))}


def origin_and_params(p: Probe) -> dict[str, Any]:
    out: dict[str, Any] = {"origin_msgs_unasked": len(p.msgs("GPS_GLOBAL_ORIGIN")),
                           "origin_request": p.command(mav.MAV_CMD_REQUEST_MESSAGE, 49)}
    time.sleep(1.0)
    origin = p.latest("GPS_GLOBAL_ORIGIN")
    out["origin"] = None if origin is None else [origin.latitude, origin.longitude,
                                                 origin.altitude]
    for name in ("COM_OBL_RC_ACT", "COM_OF_LOSS_T", "COM_DISARM_LAND", "NAV_DLL_ACT"):
        since = p.now()
        p.send("param_request_read_send", 1, 1, name.encode(), -1)
        p.wait(lambda n=name, s=since: any(m.param_id == n for _, m in p.msgs("PARAM_VALUE", s)),
               2.0)
        got = [m for _, m in p.msgs("PARAM_VALUE", since) if m.param_id == name]
        if not got:
            out[name] = "no answer"
            continue
        m = got[0]
        value = m.param_value if m.param_type == mav.MAV_PARAM_TYPE_REAL32 else \
            struct.unpack("<i", struct.pack("<f", m.param_value))[0]
        out[name] = f"{value:g} {mav.enums['MAV_PARAM_TYPE'][m.param_type].name[15:]}" \
            f" (wire {m.param_value:g})"
        out["param_count"] = m.param_count
    return out


def z_m(p: Probe, since: float) -> np.ndarray:
    """(T, 3) time, z, vz from LOCAL_POSITION_NED since ``since``."""
    return np.array([(t, m.z, m.vz) for t, m in p.msgs("LOCAL_POSITION_NED", since)])


def fly(p: Probe) -> dict[str, Any]:
    out: dict[str, Any] = {}
    p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 20000)     # 50 Hz position
    p.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 100000)   # 10 Hz landed_state
    ground = z_m(p, p.now() - 3.0)[:, 1]
    out["ground_z_m"] = [round(float(ground.mean()), 3), round(float(ground.min()), 3),
                         round(float(ground.max()), 3)]
    p.vel_ned_m_s = (0.0, 0.0, 0.0)
    time.sleep(1.5)
    out["offboard"] = p.command(mav.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    out["arm"] = p.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t_arm = p.now()
    p.vel_ned_m_s = (0.0, 0.0, -1.0)
    up = p.wait(lambda: (m := p.latest("LOCAL_POSITION_NED")) is not None
                and m.z < ground.mean() - 2.0, 30.0)
    in_air = first(p, "EXTENDED_SYS_STATE", lambda m: m.landed_state == mav.MAV_LANDED_STATE_IN_AIR)
    out["in_air_after_arm_s"] = None if in_air is None else round(in_air - t_arm, 2)
    out["climb_2m_after_arm_s"] = None if up is None else round(up - t_arm, 2)
    p.vel_ned_m_s = (0.0, 0.0, 0.0)
    time.sleep(4.0)
    t_step = p.now()
    p.vel_ned_m_s = (1.0, 0.0, 0.0)
    time.sleep(7.0)
    p.vel_ned_m_s = (0.0, 0.0, 0.0)
    step = [m for _, m in p.msgs("LOCAL_POSITION_NED", t_step)]
    out.update(step_response(np.array([((m.time_boot_ms - step[0].time_boot_ms) * 1e-3, m.vx)
                                       for m in step])))
    time.sleep(4.0)
    p.vel_ned_m_s = None                                         # setpoints stop
    time.sleep(0.1)
    t_last = p.last_setpoint_s
    changed = p.wait(lambda: (m := p.latest("HEARTBEAT")) is not None
                     and mode_name(m.custom_mode) != "OFFBOARD", 10.0)
    hb = p.latest("HEARTBEAT")
    out["loss_action"] = mode_name(hb.custom_mode) if changed else "stays OFFBOARD"
    out["loss_after_s"] = None if changed is None else round(changed - t_last, 2)
    p.vel_ned_m_s = (0.0, 0.0, 0.0)                            # back to OFFBOARD at 2 m
    time.sleep(0.5)
    out["offboard_again"] = p.command(mav.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    hover_at(p, ground.mean() - 2.0, 20.0)
    p.vel_ned_m_s = None
    t_land = p.now()
    out["land"] = p.command(mav.MAV_CMD_NAV_LAND, 0, 0, 0, float("nan"), float("nan"),
                            float("nan"), float("nan"))
    out.update(landing(p, t_land, ground.mean()))
    return out


def hover_at(p: Probe, z_target_m: float, timeout_s: float) -> None:
    """Velocity setpoints toward local z = ``z_target_m`` until 2 s steady there."""
    end, steady_from = p.now() + timeout_s, None
    while p.now() < end:
        m = p.latest("LOCAL_POSITION_NED")
        if m is not None:
            p.vel_ned_m_s = (0.0, 0.0, float(np.clip(z_target_m - m.z, -1.0, 1.0)))
            near = abs(m.z - z_target_m) < 0.15 and abs(m.vz) < 0.1
            steady_from = (steady_from or p.now()) if near else None
            if steady_from is not None and p.now() - steady_from > 2.0:
                return
        time.sleep(0.05)


def step_response(vx: np.ndarray) -> dict[str, Any]:
    """Dead time, t63, t90, peak acceleration (0.1 s difference, the vehicle's own timestamps,
    as tests/unit/sitl_probe.py) and the last second's mean of a 1 m/s step."""
    t, v = vx[:, 0], vx[:, 1]
    def cross(level: float) -> float | None:
        hit = np.flatnonzero(v >= level)
        return round(float(t[hit[0]]), 2) if hit.size else None
    n = max(1, round(0.1 / float(np.median(np.diff(t)))))
    accel = (v[n:] - v[:-n]) / (t[n:] - t[:-n])
    return {"step_dead_s": cross(0.05), "step_t63_s": cross(0.63), "step_t90_s": cross(0.9),
            "step_peak_accel_m_s2": round(float(accel.max()), 2),
            "step_end_m_s": round(float(v[t > t[-1] - 1.0].mean()), 2),
            "step_peak_m_s": round(float(v.max()), 2)}


def landing(p: Probe, t_land: float, ground_z: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    low = p.wait(lambda: (m := p.latest("LOCAL_POSITION_NED")) is not None
                 and m.z > ground_z - 0.3 and abs(m.vz) < 0.15, 30.0)
    tries: list[tuple[float, str]] = []
    while low is not None and p.now() - low < 20.0:
        hb = p.latest("HEARTBEAT")
        if hb is not None and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
            break
        result = p.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, timeout_s=0.5)
        tries.append((p.now(), result))
        if result == "ACCEPTED":
            break
        time.sleep(0.3)
    time.sleep(3.0)
    z = z_m(p, t_land)
    rest = float(np.median(z[z[:, 0] > z[-1, 0] - 2.0, 1]))
    touch = float(z[np.flatnonzero(z[:, 1] >= rest - 0.05)[0], 0])
    on_ground = next((t for t, m in p.msgs("EXTENDED_SYS_STATE", t_land)
                      if m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND), None)
    disarmed = next((t for t, m in p.msgs("HEARTBEAT", t_land)
                     if not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED), None)
    accepted = next((t for t, r in tries if r == "ACCEPTED"), None)
    out.update({
        "touchdown_after_land_s": round(touch - t_land, 2),
        "on_ground_after_land_s": None if on_ground is None else round(on_ground - t_land, 2),
        "disarm_accepted_after_land_s": None if accepted is None else round(accepted - t_land,
                                                                            2),
        "rest_z_m": round(rest, 3),
        "on_ground_after_touchdown_s": None if on_ground is None else round(on_ground - touch, 2),
        "disarm_tries": sorted({r for _, r in tries}),
        "disarm_accepted_after_touchdown_s": None if accepted is None else round(accepted - touch,
                                                                                  2),
        "disarmed_after_touchdown_s": None if disarmed is None else round(disarmed - touch, 2),
    })
    return out


def boot(target: str, run_dir: Path, seed: int = 1) -> tuple[subprocess.Popen[bytes], str]:
    """Start the target; its process and the GCS endpoint."""
    env = {**os.environ, "PX4_PARAM_SDLOG_MODE": "-1", "PX4_PARAM_MAV_SYS_ID": "1",
           "PX4_RUN_DIR": str(run_dir)}
    out = (run_dir / f"{target}.txt").open("wb")
    if target == "px4-sitl":
        from tests.sitl.px4 import _free_instance, px4_package
        n = _free_instance(set())
        cmd = [str(px4_package(run_dir)), str(n)]
        endpoint = f"udpout:127.0.0.1:{18570 + n}"
    else:
        port = free_udp_ports(1)
        cmd = [sys.executable, "-m", "sitl_mock", "--autopilot", "px4", "--gcs", "none",
               "--base-port", str(port), "--seed", str(seed)]
        endpoint = f"udpout:127.0.0.1:{port}"
    proc = subprocess.Popen(cmd, env=env, cwd=run_dir, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)
    return proc, endpoint


def measure(target: str, seed: int = 1) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="autopilot_table_") as tmp:
        t0 = time.monotonic()
        proc, endpoint = boot(target, Path(tmp), seed)
        p = Probe(endpoint, t0)
        try:
            result: dict[str, Any] = {"target": target, **startup(p)}
            result["streams_hz"] = streams(p)
            result.update(origin_and_params(p))
            result.update(fly(p))
            texts = [m.text.rstrip("\t") for _, m in p.msgs("STATUSTEXT")]
            result["texts"] = list(dict.fromkeys(texts))
            return result
        finally:
            p.close()
            proc.terminate()
            try:
                proc.wait(10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _s(x: Any, unit: str = " s") -> str:
    return "—" if x is None else f"{x:.2f}{unit}" if isinstance(x, float) else f"{x}{unit}"


def rows(r: dict[str, Any]) -> dict[str, str]:
    """One measured run -> the table's rows (one line each)."""
    hz = r["streams_hz"]
    fast = sorted(k for k, v in hz.items() if v >= 40)
    return {
        "start-up: first HEARTBEAT / LOCAL_POSITION_NED / GPS_GLOBAL_ORIGIN / STANDBY / ready "
        "(pre-arm bit), s after process start":
            " / ".join(_s(r[k], "") for k in ("first_heartbeat_s", "first_local_position_s",
                                               "first_origin_s", "standby_s", "ready_s")),
        "default streams (5 s, nothing requested)":
            f"{len(hz)} types; {len(fast)} at {min((hz[k] for k in fast), default=0):.0f}-"
            f"{max((hz[k] for k in fast), default=0):.0f} Hz",
        "GPS_GLOBAL_ORIGIN": f"{r['origin_msgs_unasked']} unasked; REQUEST_MESSAGE "
                             f"{r['origin_request']}; alt {r['origin'][2] / 1000:.2f} m"
        if r["origin"] else f"REQUEST_MESSAGE {r['origin_request']}, none",
        "parameters": f"{r.get('param_count')}; COM_OBL_RC_ACT {r['COM_OBL_RC_ACT']}; "
                      f"COM_OF_LOSS_T {r['COM_OF_LOSS_T']}",
        "local z on the ground (mean)": _s(r["ground_z_m"][0], " m"),
        "OFFBOARD from the ground: IN_AIR / 2 m up, s after arming":
            f"{_s(r['in_air_after_arm_s'], '')} / {_s(r['climb_2m_after_arm_s'], '')}",
        "1 m/s velocity step: dead / t63 / t90 (s), peak accel, end speed":
            f"{_s(r['step_dead_s'], '')} / {_s(r['step_t63_s'], '')} / "
            f"{_s(r['step_t90_s'], '')}; {r['step_peak_accel_m_s2']:.2f} m/s²; "
            f"{r['step_end_m_s']:.2f} m/s",
        "setpoints stop (COM_OBL_RC_ACT default)":
            f"{r['loss_action']} after {_s(r['loss_after_s'])}",
        "MAV_CMD_NAV_LAND from 2 m: touchdown / ON_GROUND / disarm accepted, s after the command":
            f"{_s(r['touchdown_after_land_s'], '')} / {_s(r['on_ground_after_land_s'], '')} / "
            f"{_s(r['disarm_accepted_after_land_s'], '')}",
        "GCS disarm after touchdown: answers, accepted after":
            f"{', '.join(r['disarm_tries'])}; {_s(r['disarm_accepted_after_touchdown_s'])}",
        "status texts": "; ".join(f'"{t}"' for t in r["texts"] if t and not t.startswith("[")),
    }


def compare(paths: list[Path]) -> str:
    """Markdown: one column per target, several runs of one target joined by ' | '."""
    runs: dict[str, list[dict[str, str]]] = {}
    for path in paths:
        r = json.loads(path.read_text())
        runs.setdefault(r["target"], []).append(rows(r))
    targets = list(runs)
    lines = [f"| row | {' | '.join(targets)} |", "|---" * (len(targets) + 1) + "|"]
    for key in next(iter(runs.values()))[0]:
        cells = ["<br>".join(dict.fromkeys(run[key] for run in runs[t])) for t in targets]
        lines.append(f"| {key} | {' | '.join(cells)} |")
    return "\n".join(lines)


def main() -> None:
    stop_children_on_sigterm()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--target", choices=("px4-sitl", "mock"))
    ap.add_argument("--out", type=Path)
    ap.add_argument("--seed", type=int, default=1, help="sitl-mock's --seed (its draws)")
    ap.add_argument("--compare", nargs="+", type=Path, metavar="RUN.json")
    args = ap.parse_args()
    if args.compare:
        print(compare(args.compare))
        return
    result = measure(args.target, args.seed)
    text = json.dumps(result, indent=1)
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
