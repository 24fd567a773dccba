"""libmotioncapture (PyPI ``motioncapture``: vicon, optitrack, qualisys, vrpn, ...) in a subprocess.

``connect()`` and ``waitForNextFrame()`` block while holding the GIL, so the library never runs
inside the daemon: this module's ``main`` runs in a child process, reads frames, and re-sends
them as mocap wire datagrams (docs/mocap.md) to the daemon's own UDP mocap receiver on loopback.
The daemon then treats a lab system exactly like the sitl-mock feed.

Rigid-body names map to ids with ``mocap.body_names`` ({"cf1" = 1}); otherwise the trailing
digits of the name are the id ("drone7" -> 7), and a name without digits is skipped.

    python -m gcs.io.motioncapture_bridge --type vicon --option hostname=10.0.0.5 \\
        --target 127.0.0.1:25000 [--name cf1=1 ...]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import re
import socket
import sys
import time
from collections.abc import AsyncIterator

import numpy as np

from drca_common.mocap_wire import encode_frame
from gcs.errors import LinkError
from gcs.procs import terminate
from gcs.settings import MocapSettings

_DIGITS = re.compile(r"(\d+)$")


def body_id(name: str, names: dict[str, int]) -> int | None:
    """The id of a rigid body: explicit mapping first, else the name's trailing digits."""
    if name in names:
        return names[name]
    match = _DIGITS.search(name)
    return int(match.group(1)) if match else None


def bridge_args(settings: MocapSettings, port: int) -> list[str]:
    args = ["--type", settings.type, "--target", f"127.0.0.1:{port}"]
    options = dict(settings.options)
    if settings.host:
        options.setdefault("hostname", settings.host)
    for key, value in options.items():
        args += ["--option", f"{key}={value}"]
    for name, ident in settings.body_names.items():
        args += ["--name", f"{name}={ident}"]
    return args


@contextlib.asynccontextmanager
async def start_bridge(settings: MocapSettings, port: int) -> AsyncIterator[None]:
    """Run the bridge for the daemon's receiver on ``port``; stop it on exit."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs.io.motioncapture_bridge", *bridge_args(settings, port),
        stderr=asyncio.subprocess.PIPE)
    try:
        await asyncio.sleep(0.2)
        if proc.returncode is not None:
            err = (await proc.stderr.read()).decode().strip() if proc.stderr else ""
            raise LinkError(f"mocap: motioncapture bridge ({settings.type}) exited: {err}")
        yield
    finally:
        await terminate(proc, 3.0)


def _pair(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key, value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="motioncapture_bridge", description=__doc__.splitlines()[0])
    ap.add_argument("--type", required=True)
    ap.add_argument("--target", required=True, help="HOST:PORT of the daemon's mocap receiver")
    ap.add_argument("--option", type=_pair, action="append", default=[])
    ap.add_argument("--name", type=_pair, action="append", default=[])
    args = ap.parse_args(argv)
    host, _, port = args.target.rpartition(":")
    names = {k: int(v) for k, v in args.name}
    # the blocking C++ library is only ever imported in this process
    import motioncapture

    try:
        mc = motioncapture.connect(args.type, dict(args.option))
    except Exception as exc:  # the library raises plain RuntimeError subclasses
        print(f"motioncapture: cannot connect to {args.type}: {exc}", file=sys.stderr)
        return 2
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    frame = 0
    while True:
        mc.waitForNextFrame()
        stamp_us = time.monotonic_ns() // 1000
        bodies = [(body_id(n, names), b) for n, b in mc.rigidBodies.items()]
        bodies = [(i, b) for i, b in bodies if i is not None]
        if bodies:
            ids = np.array([i for i, _ in bodies])
            pos = np.array([np.asarray(b.position, dtype=float) for _, b in bodies])
            quat = np.array([[b.rotation.w, b.rotation.x, b.rotation.y, b.rotation.z]
                             for _, b in bodies])
            sock.sendto(encode_frame(frame, stamp_us, ids, pos, quat), (host, int(port)))
        frame += 1


if __name__ == "__main__":
    sys.exit(main())
