"""``sitl-mock``: N simulated MAVLink quadrotors (and a mocap system) in one process.

Parses flags into a ServerConfig and runs the server until SIGINT/SIGTERM. A bad flag is one
stderr line naming it, exit status 2. Usage: docs/sitl_mock.md.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn, TypeVar

from sitl_mock.config import (
    FLAVOURS,
    SENSORS,
    VELOCITY_BUGS,
    HomeGeo,
    LinkFaults,
    MocapConfig,
    SensorFault,
    ServerConfig,
    VehicleConfig,
)
from sitl_mock.flavour import FLAVOURS as FLAVOUR_TABLES
from sitl_mock.flavour import REALISM

T = TypeVar("T")
PROG = "sitl-mock"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def _fail(message: str) -> NoReturn:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    raise SystemExit(2)


def _floats(text: str, n: int) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected {n} comma-separated numbers, got {text!r}")
    return values


def host_port(text: str) -> tuple[str, int]:
    """HOST:PORT."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def gcs_target(text: str) -> tuple[str, int] | None:
    """HOST:PORT or 'none'."""
    return None if text.lower() == "none" else host_port(text)


def starts(text: str) -> list[tuple[float, float, float]]:
    """'n,e[,alt];n,e[,alt];...' [m] -> NED start positions."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(";"))):
        parts = item.split(",")
        values = _floats(item, len(parts)) if len(parts) in (2, 3) else _floats(item, 2)
        alt = values[2] if len(values) == 3 else 0.0
        if alt < 0:
            raise argparse.ArgumentTypeError(f"start altitude must be >= 0, got {item!r}")
        out.append((values[0], values[1], -alt))
    if not out:
        raise argparse.ArgumentTypeError("no start positions")
    return out


def per_vehicle(convert: Callable[[str], T]) -> Callable[[str], tuple[int | None, T]]:
    """'[SYSID:]VALUE' -> (sysid or None for all, value)."""
    def parse(text: str) -> tuple[int | None, T]:
        head, sep, tail = text.partition(":")
        if sep and head.isdigit():
            return int(head), convert(tail)
        return None, convert(text)
    return parse


def _number(lo: float, hi: float, scale: float = 1.0) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be in [{lo:g}, {hi:g}], got {value:g}")
        return value * scale
    return parse


def _choice(options: Sequence[str]) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if text not in options:
            raise argparse.ArgumentTypeError(f"expected one of {', '.join(options)}; got "
                                             f"{text!r}")
        return text
    return parse


def sensor_fault(text: str) -> SensorFault:
    """SENSOR[@T_S]."""
    sensor, _, at = text.partition("@")
    if sensor not in SENSORS:
        raise argparse.ArgumentTypeError(f"sensor must be one of {', '.join(SENSORS)}")
    return SensorFault(sensor, _number(0, 1e6)(at) if at else 0.0)


def param(text: str) -> tuple[str, float]:
    """NAME=VALUE."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name.strip().upper(), _number(-1e9, 1e9)(value)


def signing_key(text: str) -> bytes:
    """64 hex digits (32 bytes)."""
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise argparse.ArgumentTypeError("expected 64 hex digits") from None
    if len(key) != 32:
        raise argparse.ArgumentTypeError(f"expected 64 hex digits (32 bytes), got {len(key)} "
                                         "bytes")
    return key


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Simulated MAVLink 2 quadrotors (PX4 or ArduPilot "
                "flavour) and a mocap emulator, for real MAVLink clients. See docs/sitl_mock.md.")
    a = p.add_argument
    a("--vehicles", type=int, metavar="N", help="number of vehicles, sysid 1..N (default: as "
      "many as --start/--mission give, else 1)")
    a("--base-port", type=int, default=18570, metavar="P",
      help="vehicle sysid s binds P+s-1 (default 18570; 0: any free port)")
    a("--host", default="127.0.0.1", help="address the vehicle sockets bind (default 127.0.0.1)")
    a("--autopilot", type=_choice(list(FLAVOURS)), default="px4", help="px4 (default) or "
      "ardupilot")
    a("--gcs", type=gcs_target, default=("127.0.0.1", 14540), metavar="HOST:PORT|none",
      help="push telemetry here from the start (default 127.0.0.1:14540)")
    a("--gcs-mode", type=_choice(["per-vehicle", "shared"]), default="per-vehicle",
      help="per-vehicle: sysid s pushes to PORT+s-1 (PX4 SITL, default); shared: all to PORT")
    a("--mission", metavar="FILE", help="start positions from a mission file's vehicle "
      "declarations")
    a("--start", type=starts, metavar="'n,e[,alt];...'",
      help="start positions [m; north, east, altitude up]")
    a("--spacing", type=_number(0.5, 1000), default=2.0, metavar="M",
      help="grid spacing of default start positions (default 2 m)")
    a("--home", type=lambda s: _floats(s, 3), metavar="LAT,LON,ALT",
      help="geodetic position of the local origin (default 47.397742,8.545594,488)")
    a("--loss", type=per_vehicle(_number(0, 0.99)), action="append", default=[],
      metavar="[SYSID:]P", help="packet loss probability per datagram and direction")
    a("--latency-ms", type=per_vehicle(_number(0, 10000, 1e-3)), action="append", default=[],
      metavar="[SYSID:]MS", help="added one-way latency")
    a("--command-delay-s", type=per_vehicle(_number(0, 10)), action="append", default=[],
      metavar="[SYSID:]S", help="extra delay GCS -> vehicle (the thesis's 0-3 s study)")
    a("--velocity-bug", type=per_vehicle(_choice(VELOCITY_BUGS)), action="append",
      default=[], metavar="SYSID:MODE", help=f"corrupt reported velocity: "
      f"{', '.join(VELOCITY_BUGS)}")
    a("--heading-error", type=per_vehicle(_number(-180, 180)), action="append", default=[],
      metavar="[SYSID:]DEG", help="the estimator's heading is off by DEG (clockwise): reported "
      "velocity turned by it, setpoints flown in its terms (PX4 SIH on GPS: 20-40)")
    a("--sensor-fault", type=per_vehicle(sensor_fault), action="append", default=[],
      metavar="SYSID:SENSOR[@T]", help=f"fail a sensor at T s ({', '.join(SENSORS)})")
    a("--param", type=per_vehicle(param), action="append", default=[],
      metavar="[SYSID:]NAME=VALUE", help="parameter override at boot")
    a("--signing-key", type=signing_key, metavar="HEX", help="MAVLink 2 signing key (64 hex)")
    a("--truth-log", metavar="PATH", default=None,
      help="write every tick's true positions to PATH (drca_common/truth_log.py format): what "
           "a networked run is graded on, beside the daemon's belief")
    a("--mocap", type=host_port, metavar="HOST:PORT", help="publish mocap frames here")
    a("--mocap-rate-hz", type=_number(1, 1000), default=100.0, metavar="HZ")
    a("--mocap-latency-ms", type=_number(0, 1000, 1e-3), default=0.010, metavar="MS")
    a("--mocap-noise-m", type=_number(0, 1), default=0.0005, metavar="M",
      help="Gaussian position noise, std per axis (default 0.0005)")
    a("--mocap-drop", type=_number(0, 0.99), default=0.0, metavar="P",
      help="probability of dropping a frame")
    a("--mocap-origin", type=lambda s: _floats(s, 3), default=(0.0, 0.0, 0.0),
      metavar="N,E,D", help="NED position of the mocap origin [m] (default 0,0,0)")
    a("--mocap-yaw-deg", type=_number(-360, 360), default=0.0, metavar="DEG",
      help="mocap x/y axes = east/north turned this much counter-clockwise (default 0)")
    a("--speedup", type=_number(0.1, 100), default=1.0, metavar="X",
      help="simulated seconds per wall second (default 1)")
    a("--tick-hz", type=_number(10, 1000), default=100.0, metavar="HZ",
      help="physics/telemetry tick (default 100; also the highest message rate)")
    a("--seed", type=int, default=0, help="seed of loss, noise and the measured ranges each "
      "vehicle draws (start-up, land detector, z offset)")
    a("--ideal", action="store_true", help="today's instant vehicle: ready and streaming at "
      "boot, one shared frame, fast response (default: the measured real autopilot)")
    a("--ekf-warmup-s", type=_number(0, 600), metavar="S", help="realistic: seconds from boot "
      "to the EKF origin (ArduPilot, default 28 as measured) or to ready-to-arm (PX4, default "
      "5.4-7.5); tests shorten it")
    return p


def _start_positions(args: argparse.Namespace
                     ) -> tuple[list[int], list[tuple[float, float, float]]]:
    if args.mission and args.start:
        _fail("argument --start: not allowed with --mission")
    if args.mission:
        from gcs.errors import GcsError
        from gcs.mission import load_mission
        try:
            decls = load_mission(args.mission).vehicles
        except GcsError as exc:
            _fail(f"argument --mission: {exc}")
        ids = [d.sys_id for d in decls]
        pos = [(d.start_ne_m[0], d.start_ne_m[1], -d.start_alt_m) for d in decls]
    elif args.start:
        ids, pos = list(range(1, len(args.start) + 1)), args.start
    else:
        n = args.vehicles or 1
        cols = math.ceil(math.sqrt(n))
        ids = list(range(1, n + 1))
        pos = [((i // cols) * args.spacing, (i % cols) * args.spacing, 0.0) for i in range(n)]
    if args.vehicles is not None and args.vehicles != len(ids):
        _fail(f"argument --vehicles: {args.vehicles} given but "
              f"{'--mission' if args.mission else '--start'} declares {len(ids)} vehicles")
    if not 1 <= len(ids) <= 250:
        _fail(f"argument --vehicles: must be 1..250, got {len(ids)}")
    return ids, pos


def _pick(items: list[tuple[int | None, T]], sys_id: int, flag: str, ids: list[int],
          default: T) -> T:
    value = default
    for target, item in items:
        if target is not None and target not in ids:
            _fail(f"argument {flag}: no vehicle with sysid {target}")
        if target is None or target == sys_id:
            value = item
    return value


def config_from_args(args: argparse.Namespace) -> ServerConfig:
    """ServerConfig from parsed flags; exits 2 with one line on an inconsistent combination."""
    ids, pos = _start_positions(args)
    vehicles = []
    for sys_id, start in zip(ids, pos, strict=True):
        faults = LinkFaults(_pick(args.loss, sys_id, "--loss", ids, 0.0),
                            _pick(args.latency_ms, sys_id, "--latency-ms", ids, 0.0),
                            _pick(args.command_delay_s, sys_id, "--command-delay-s", ids, 0.0))
        for target, _ in args.velocity_bug + args.sensor_fault:
            if target is None:
                _fail("argument --velocity-bug/--sensor-fault: needs SYSID:")
        overrides = tuple(item for target, item in args.param if target in (None, sys_id))
        known = ({name for name, _ in FLAVOUR_TABLES[args.autopilot].params} if args.ideal
                 else {name for name, _, _ in REALISM[args.autopilot].params})
        for name, _ in overrides:
            if name not in known:
                _fail(f"argument --param: unknown {args.autopilot} parameter {name!r} "
                      f"(known: {', '.join(sorted(known))})")
        vehicles.append(VehicleConfig(
            sys_id=sys_id, flavour=args.autopilot, start_ned_m=start, faults=faults,
            velocity_bug=_pick(args.velocity_bug, sys_id, "--velocity-bug", ids, None),
            heading_error_deg=_pick(args.heading_error, sys_id, "--heading-error", ids, 0.0),
            sensor_fault=_pick(args.sensor_fault, sys_id, "--sensor-fault", ids, None),
            params=overrides, ideal=args.ideal, ekf_warmup_s=args.ekf_warmup_s))
    _pick(args.param, 0, "--param", ids, None)
    mocap = None
    if args.mocap:
        mocap = MocapConfig(args.mocap, args.mocap_rate_hz, args.mocap_latency_ms,
                            args.mocap_noise_m, args.mocap_drop, args.mocap_origin,
                            args.mocap_yaw_deg, args.seed)
    try:
        home = HomeGeo(*args.home) if args.home else HomeGeo()
        return ServerConfig(tuple(vehicles), host=args.host, base_port=args.base_port,
                            gcs=args.gcs, gcs_per_vehicle=args.gcs_mode == "per-vehicle",
                            signing_key=args.signing_key, tick_hz=args.tick_hz,
                            speedup=args.speedup, home=home, mocap=mocap, seed=args.seed,
                            truth_log=args.truth_log)
    except ValueError as exc:
        flags = {"base_port": "--base-port", "gcs port": "--gcs", "lat_deg": "--home",
                 "lon_deg": "--home", "alt_amsl_m": "--home", "vehicles": "--vehicles"}
        flag = next((f for k, f in flags.items() if str(exc).startswith(k)), "--vehicles")
        _fail(f"argument {flag}: {exc}")


async def serve(cfg: ServerConfig) -> None:
    """Run until SIGINT or SIGTERM."""
    from sitl_mock.server import SitlServer
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        async with SitlServer(cfg) as server:
            for vc, port in zip(cfg.vehicles, server.ports, strict=True):
                gcs = cfg.gcs_target(vc.sys_id)
                n, e, d = vc.start_ned_m
                print(f"sysid {vc.sys_id} {vc.flavour} udp {cfg.host}:{port}"
                      f" gcs {'-' if gcs is None else f'{gcs[0]}:{gcs[1]}'}"
                      f" start n={n:g} e={e:g} alt={abs(d):g}"
                      f" {'ideal' if vc.ideal else 'realistic'}", flush=True)
            if cfg.mocap is not None:
                print(f"mocap {cfg.mocap.target[0]}:{cfg.mocap.target[1]} "
                      f"{cfg.mocap.rate_hz:g} Hz", flush=True)
            async with asyncio.TaskGroup() as tg:
                watcher = tg.create_task(server.wait())  # a failing tick loop ends us too
                await stop.wait()
                watcher.cancel()
            skipped = sum(v.streams.skipped for v in server.vehicles)
            print(f"sitl-mock stopped after {server.now_s():.1f} s simulated: "
                  f"{server.ticks} ticks, {skipped} stream messages skipped (late ticks), "
                  f"{server.overruns} overruns", flush=True)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    try:
        asyncio.run(serve(cfg))
    except OSError as exc:
        sys.stderr.write(f"{PROG}: error: cannot bind/send: {exc}\n")
        return 1
    return 0


__all__ = ["build_parser", "config_from_args", "main", "serve"]
