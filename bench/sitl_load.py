"""Load benchmark of sitl_mock: N vehicles streaming LOCAL_POSITION_NED at 50 Hz in real time.

Starts the real ``sitl-mock`` process (``python -m sitl_mock``) for each N, with every vehicle
pushing to one receiver socket in this process (``--gcs-mode shared``). The receiver asks each
vehicle for LOCAL_POSITION_NED at 50 Hz with SET_MESSAGE_INTERVAL (as a client would), waits
for the acks, then counts frames for a window. The simulator's CPU time is read from
/proc/<pid>/stat over the same window (Linux). Every other stream keeps its default rate
(HEARTBEAT 1, SYS_STATUS 1, EXTENDED_SYS_STATE 5, ATTITUDE 10, GLOBAL_POSITION_INT 10,
HOME_POSITION 0.5, BATTERY_STATUS 0.5 Hz).

    python bench/sitl_load.py                      # N = 25, 50, 100, 200; 10 s windows
    python bench/sitl_load.py --vehicles 100 --window-s 30

Prints a markdown table and the command line.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench.report import stop_children_on_sigterm, write_section
from gcs.io.ports import free_udp_ports

LOCALHOST = "127.0.0.1"
LPN_ID = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ACK_ID = mav.MAVLINK_MSG_ID_COMMAND_ACK
RATE_HZ = 50.0




def cpu_s(pid: int) -> float:
    """utime + stime of a process [s] (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def frames(data: bytes):
    """(sysid, msgid, payload) of each MAVLink 2 frame in a datagram (header scan only)."""
    i, n = 0, len(data)
    while i + 12 <= n and data[i] == 0xFD:
        length, incompat = data[i + 1], data[i + 2]
        sysid = data[i + 5]
        msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
        yield sysid, msgid, data[i + 10:i + 10 + length]
        i += 12 + length + (13 if incompat & 1 else 0)


@dataclass
class Result:
    n: int
    lpn_hz: float
    datagrams_hz: float
    cpu_frac: float
    realtime: float
    min_vehicle_hz: float
    overruns: str
    skipped: str


def run(n: int, window_s: float, warmup_s: float) -> Result:
    gcs_port = free_udp_ports(1)
    base = free_udp_ports(n)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    rx.bind((LOCALHOST, gcs_port))
    argv = [sys.executable, "-m", "sitl_mock", "--vehicles", str(n), "--base-port", str(base),
            "--gcs", f"{LOCALHOST}:{gcs_port}", "--gcs-mode", "shared", "--ideal"]
    with subprocess.Popen(argv, stdout=subprocess.PIPE, text=True) as proc:
        try:
            for _ in range(n):
                proc.stdout.readline()
            request_rates(rx, n, base)
            rx.settimeout(0.2)
            drain(rx, warmup_s)
            t0, c0 = time.monotonic(), cpu_s(proc.pid)
            counts, datagrams, boot = count(rx, window_s)
            wall, cpu = time.monotonic() - t0, cpu_s(proc.pid) - c0
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=15)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
            rx.close()
    last = out.strip().splitlines()[-1] if out.strip() else ""
    parts = last.split(",")
    overruns = parts[-1].split()[0] if "overruns" in last else "?"
    skipped = parts[-2].split()[0] if "skipped" in last else "?"
    (b0, w0), (b1, w1) = boot
    return Result(n, sum(counts.values()) / wall, datagrams / wall, cpu / wall,
                  (b1 - b0) / 1000.0 / (w1 - w0), min(counts.get(s, 0) for s in
                                                       range(1, n + 1)) / wall, overruns,
                  skipped)


def request_rates(rx: socket.socket, n: int, base: int) -> None:
    """SET_MESSAGE_INTERVAL(LOCAL_POSITION_NED, 20 ms) to every vehicle, until all acked."""
    codec = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    pending = set(range(1, n + 1))
    rx.settimeout(0.05)
    deadline = time.monotonic() + 20.0
    while pending and time.monotonic() < deadline:
        for sys_id in pending:
            msg = mav.MAVLink_command_long_message(sys_id, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                                                   0, LPN_ID, 1e6 / RATE_HZ, 0, 0, 0, 0, 0)
            rx.sendto(msg.pack(codec), (LOCALHOST, base + sys_id - 1))
        end = time.monotonic() + 0.5
        while time.monotonic() < end and pending:
            try:
                data = rx.recv(65536)
            except TimeoutError:
                continue
            for sys_id, msgid, _ in frames(data):
                if msgid == ACK_ID:
                    pending.discard(sys_id)
    if pending:
        raise RuntimeError(f"{len(pending)} vehicles did not ack SET_MESSAGE_INTERVAL")


def drain(rx: socket.socket, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            rx.recv(65536)
        except TimeoutError:
            pass


def count(rx: socket.socket, seconds: float):
    counts: dict[int, int] = {}
    datagrams = 0
    boot = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            data = rx.recv(65536)
        except TimeoutError:
            continue
        datagrams += 1
        for sys_id, msgid, payload in frames(data):
            if msgid == LPN_ID:
                counts[sys_id] = counts.get(sys_id, 0) + 1
                if sys_id == 1:
                    ms = struct.unpack_from("<I", payload.ljust(4, b"\0"))[0]
                    boot.append((ms, time.monotonic()))
    return counts, datagrams, (boot[0], boot[-1])


def main() -> None:
    stop_children_on_sigterm()
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--vehicles", type=int, nargs="+", default=[25, 50, 100, 200])
    p.add_argument("--window-s", type=float, default=10.0)
    p.add_argument("--warmup-s", type=float, default=2.0)
    p.add_argument("--write", type=Path, help="update this markdown file's sitl_load section")
    args = p.parse_args()
    rows = []
    for n in args.vehicles:
        r = run(n, args.window_s, args.warmup_s)
        rows.append(r)
        print(f"N={n}: {r.lpn_hz:.0f} LPN/s, CPU {100 * r.cpu_frac:.1f}% of a core",
              file=sys.stderr, flush=True)
    lines = [
        "## sitl-mock load (`bench/sitl_load.py`)", "",
        f"Command: `.venv/bin/python bench/sitl_load.py --vehicles "
        f"{' '.join(map(str, args.vehicles))} --window-s {args.window_s:g}"
        f"{' --write ' + str(args.write) if args.write else ''}` ({os.cpu_count()} CPUs, "
        f"Python {sys.version.split()[0]}). Target: 100 vehicles with LOCAL_POSITION_NED at "
        "50 Hz in real time below half a core.", "",
        "| vehicles | LPN received /s (target N x 50) | min per vehicle /s | datagrams /s | "
        "sim time / wall | CPU (% of one core) | CPU per vehicle (% core) | tick overruns | "
        "messages skipped by late ticks (whole run) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r.n} | {r.lpn_hz:.0f} ({100 * r.lpn_hz / (50 * r.n):.1f}%) | "
                     f"{r.min_vehicle_hz:.1f} | {r.datagrams_hz:.0f} | {r.realtime:.3f} | "
                     f"{100 * r.cpu_frac:.1f} | {100 * r.cpu_frac / r.n:.3f} | {r.overruns} | "
                     f"{r.skipped} |")
    print("\n".join(lines))
    if args.write:
        write_section(args.write, "sitl_load", "\n".join(lines))


if __name__ == "__main__":
    main()
