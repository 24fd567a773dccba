"""The daemon's setpoint send path at one tick: the compiled encoder-sender against the path it
replaced, side by side, to N real udpout transports over loopback.

* compiled: the loop's gcs.io.mavlink.setpoints.SetpointSender (gcs/kernels/setpoint_numba.py
  encodes every frame and writes each to its transport's socket in one call; one .tlog write);
* reference: the numpy encoder (drca_common.setpoint_frames.velocity_frames, each codec's
  sequence number taken per link) and one ``Transport.send_frame`` per frame (asyncio's
  ``sendto`` and one .tlog record each): the daemon's path until 2026-12-24;
* syscalls: only the N ``send`` calls on the same sockets, from the same compiled loop with
  frames prepared beforehand (what no Python can remove).

Receivers: N sockets in a child process, each an asyncio reader (as sitl-mock's vehicles are),
so every datagram wakes a real reader. The three are interleaved, 5 ms apart (a tick's gap
leaves caches cold, as in the loop), medians of wall time.

    .venv/bin/python bench/setpoint_send.py [--sizes 10,100,250] [--write BENCHMARKS.md]
"""

from __future__ import annotations

import asyncio
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import publish, sizes_and_write
from drca_common.setpoint_frames import velocity_frames
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mavlink.setpoints import SetpointSender
from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mavlink.transport import Transports
from gcs.kernels.setpoint_numba import encode_send
from gcs.settings import VehicleSettings

ROUNDS, GAP_S = 400, 0.005
RECEIVERS = """
import asyncio, socket, sys
socks = []
for _ in range(int(sys.argv[1])):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0)); s.setblocking(False); socks.append(s)
print(" ".join(str(s.getsockname()[1]) for s in socks), flush=True)
loop = asyncio.new_event_loop()
def drain(s):
    try:
        while True:
            s.recv(512)
    except BlockingIOError:
        pass
for s in socks:
    loop.add_reader(s.fileno(), drain, s)
loop.run_forever()
"""


def reference(links: list[VehicleLink], vel: np.ndarray) -> None:
    """The replaced path: numpy frames, then one send_frame (asyncio, .tlog) per frame."""
    routes = [(link.transport, link._route) for link in links]
    seqs = [t.codec.take_seq() for t, _ in routes]
    frames = velocity_frames(np.array([t.codec.mav.srcSystem for t, _ in routes]),
                             np.array([t.codec.mav.srcComponent for t, _ in routes]),
                             np.array(seqs), np.array([link.sys_id for link in links]), vel)
    for link, (transport, route), data in zip(links, routes, frames, strict=True):
        link.stats.setpoints += 1
        assert route is not None
        if transport.send_frame(route, data):
            link.stats.sent += 1


async def measure(n: int, rounds: int = ROUNDS) -> dict[str, float]:
    """Median wall time [ms] of each path, interleaved, ``rounds`` each, the first tenth
    dropped."""
    child = subprocess.Popen([sys.executable, "-c", RECEIVERS, str(n)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        ports = [int(p) for p in child.stdout.readline().split()]
        with tempfile.TemporaryDirectory() as tmp:
            tlog = TlogWriter(Path(tmp) / "bench.tlog")
            async with Transports(255, None, tlog) as pool:
                links = []
                for sys_id, port in enumerate(ports, start=1):
                    endpoint = f"udpout:127.0.0.1:{port}"
                    link = VehicleLink(VehicleSettings(sys_id, endpoint),
                                       await pool.get(endpoint, "bench"), now_s=time.monotonic)
                    await link.__aenter__()
                    links.append(link)
                vel = np.random.default_rng(1).normal(0, 1, (n, 3))
                fds = np.array([link.transport.direct_fd for link in links])
                ids = np.array([link.frame_ids for link in links]).T
                seq = np.zeros(n, np.int64)
                sender, rows = SetpointSender(links), np.arange(n)
                paths = {"compiled": lambda: sender.send(rows, vel),
                         "reference": lambda: reference(links, vel),
                         "syscalls": lambda: encode_send(fds, seq, *ids, vel)}
                times: dict[str, list[float]] = {name: [] for name in paths}
                for _ in range(rounds):
                    for name, run in paths.items():
                        t0 = time.perf_counter()
                        run()
                        times[name].append(time.perf_counter() - t0)
                        tlog.flush_if_due()
                        await asyncio.sleep(GAP_S)
                for link in links:
                    await link.__aexit__()
            tlog.close()
    finally:
        child.kill()
        child.wait()
    return {name: statistics.median(t[rounds // 10:]) * 1e3 for name, t in times.items()}


def host_probe_ms(n: int = 100) -> float:
    """The host's quietness, as the loop benchmarks record it beside each run: the median of
    n bare ``send`` calls on loopback (the syscalls path among the others, 200 rounds each;
    0.33-0.40 ms at n = 100 in this machine's quiet hours, 0.6-1.0 ms in its busy ones)."""
    return asyncio.run(measure(n, rounds=200))["syscalls"]


def main() -> None:
    sizes, write = sizes_and_write(__doc__, "10,100,250")
    lines = [
        "## Setpoint send path (`bench/setpoint_send.py`)", "",
        f"Command: `.venv/bin/python bench/setpoint_send.py --sizes {','.join(map(str, sizes))} "
        f"--write BENCHMARKS.md` (Python {platform.python_version()}, numpy {np.__version__}). "
        "One tick's velocity setpoints to N udpout transports over loopback, each datagram "
        "read by an asyncio reader in a child process; compiled (SetpointSender: "
        "gcs/kernels/setpoint_numba.py), reference (numpy frames and one Transport.send_frame "
        "each: the path before), syscalls (the N send calls alone); interleaved, "
        f"{GAP_S * 1e3:g} ms apart, medians of {ROUNDS - ROUNDS // 10} rounds.", "",
        "| N | compiled [ms] | reference [ms] | compiled / reference | syscalls [ms] "
        "| compiled - syscalls, per vehicle [us] |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for n in sizes:
        t = asyncio.run(measure(n))
        lines.append(f"| {n} | {t['compiled']:.3f} | {t['reference']:.3f} | "
                     f"{t['compiled'] / t['reference']:.2f} | {t['syscalls']:.3f} | "
                     f"{(t['compiled'] - t['syscalls']) / n * 1e3:.2f} |")
    publish("\n".join(lines), write, "setpoint_send")


if __name__ == "__main__":
    main()
