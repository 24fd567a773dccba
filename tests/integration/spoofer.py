"""A second process that impersonates a vehicle on the ground station's ``udpin`` port.

``python -m tests.integration.spoofer --to 127.0.0.1:14550 --sysid 1`` sends, from its own
socket at ``--rate-hz``, what a hijacker would: HEARTBEATs of an armed vehicle in OFFBOARD,
LOCAL_POSITION_NED teleporting the vehicle to ``--pos-ne`` (40, -40), and MAV_RESULT_DENIED
COMMAND_ACKs addressed to the ground station (255/190) for mode, arm and stream commands. It
prints ``spoofing`` once it has sent its first burst, and runs until killed.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time

from pymavlink.dialects.v20 import common as mav

COMMANDS = (mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_COMPONENT_ARM_DISARM,
            mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAV_CMD_NAV_LAND)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--to", required=True)
    p.add_argument("--sysid", type=int, required=True)
    p.add_argument("--pos-ne", default="40,-40")
    p.add_argument("--rate-hz", type=float, default=50.0)
    args = p.parse_args()
    host, _, port = args.to.rpartition(":")
    north, east = (float(x) for x in args.pos_ne.split(","))
    node = mav.MAVLink(None, srcSystem=args.sysid, srcComponent=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    first = True
    while True:
        t_ms = int((time.monotonic() - t0) * 1000)
        frames = [mav.MAVLink_heartbeat_message(2, 12, 0x81 | 0x1C, 6 << 16, 4, 3),
                  mav.MAVLink_local_position_ned_message(t_ms, north, east, -1.0, 0, 0, 0)]
        frames += [mav.MAVLink_command_ack_message(c, mav.MAV_RESULT_DENIED, 0, 0, 255, 190)
                   for c in COMMANDS]
        sock.sendto(b"".join(f.pack(node) for f in frames), (host, int(port)))
        if first:
            print("spoofing", flush=True)
            first = False
        time.sleep(1.0 / args.rate_hz)


if __name__ == "__main__":
    sys.exit(main())
