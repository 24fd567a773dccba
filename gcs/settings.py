"""Daemon settings: frozen dataclasses read from a TOML file (docs/config.md, example in config/).

:func:`load_settings` checks every key against the dataclasses' field annotations and
:data:`RANGES` (:mod:`gcs.schema`): a new field is checked by adding it. Rules that tie values
together stay in ``__post_init__``, whose messages start with ``table.key:``.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import math
import os
import re
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.auth_settings import ZenohAuthSettings
from gcs.core.params import DrcaParams, Geofence, ParamError
from gcs.errors import ConfigError
from gcs.schema import Range, build, convert, show, table

#: mocap frame (x east, y north, z up: VICON-style ENU) -> NED.
ENU_TO_NED = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
MOCAP_SOURCES = ("udp", "motioncapture", "none")
MOCAP_FORWARDS = ("vision_position_estimate", "odometry", "none")
SHUTDOWN_ACTIONS = ("land", "hold")
FAILSAFE_MODES = ("off", "check", "set")
TICK_SOURCES = ("mocap", "clock")


_PORT_RE = re.compile(r"[0-9]{1,5}", re.ASCII)
_ZENOH_ENDPOINT_RE = re.compile(r"[a-z][a-z0-9]*/\S+", re.ASCII)
#: Where the daemon and ``drca-gcs sim`` listen, and the dashboard and ``watch`` connect, when
#: nothing else is configured (loopback: nothing leaves the machine).
DEFAULT_ZENOH_ENDPOINT = "tcp/127.0.0.1:7447"


def parse_host_port(text: str, what: str, *, allow_zero: bool = False) -> tuple[str, int]:
    """``HOST:PORT`` (ASCII digits, 1..65535; 0 too with ``allow_zero``) -> parts."""
    host, _, port = text.rpartition(":")
    low = 0 if allow_zero else 1
    if not host or not _PORT_RE.fullmatch(port) or not low <= int(port) <= 65535:
        raise ConfigError(f"{what}: expected HOST:PORT with PORT in {low}..65535, got {text!r}")
    return host, int(port)


NET_ENDPOINTS = ("udpin", "udpout", "tcp", "tcpin")
ENDPOINT_SPELLINGS = ("udpin:HOST:PORT", "udpout:HOST:PORT", "tcp:HOST:PORT", "tcpin:HOST:PORT",
                      "serial:DEVICE:BAUD", "/dev/DEVICE:BAUD")


def parse_endpoint(text: str, what: str) -> tuple[str, str, int]:
    """A MAVLink endpoint in mavutil/MAVProxy spelling -> (kind, host or device, port or baud).

    ``udpin:HOST:PORT`` (we listen), ``udpout:HOST:PORT`` (we send first), ``tcp:HOST:PORT``
    (we connect), ``tcpin:HOST:PORT`` (we listen), ``serial:DEVICE:BAUD`` or ``DEVICE:BAUD``
    with DEVICE an absolute path (``/dev/ttyUSB0:57600``; ``DEVICE,BAUD`` too, as MAVProxy).
    """
    if not isinstance(text, str):
        raise ConfigError(f"{what}: expected one of {', '.join(ENDPOINT_SPELLINGS)}, "
                          f"got {text!r}")
    kind, _, rest = text.partition(":")
    if kind in NET_ENDPOINTS:
        host, _, port = rest.rpartition(":")
        if host and _PORT_RE.fullmatch(port) and 0 < int(port) < 65536:
            return kind, host, int(port)
    else:
        spec = rest if kind == "serial" else text
        device, sep, baud = spec.rpartition(":")
        if not sep:
            device, _, baud = spec.rpartition(",")
        if device.startswith("/") and baud.isascii() and baud.isdigit() \
                and 50 <= int(baud) <= 20_000_000:
            return "serial", device, int(baud)
    raise ConfigError(f"{what}: expected one of {', '.join(ENDPOINT_SPELLINGS)}, got {text!r}")


def parse_peer(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` with a numeric IP address (compared with the datagrams' source)."""
    host, _, port = str(text).rpartition(":")
    try:
        ipaddress.ip_address(host)
    except ValueError:
        host = ""
    if not host or not (port.isascii() and port.isdigit() and 0 < int(port) < 65536):
        raise ConfigError(f"{what}: expected a numeric IP HOST:PORT, got {text!r}")
    return host, int(port)


@dataclass(frozen=True, slots=True)
class VehicleSettings:
    """One MAVLink vehicle."""

    system_id: int
    """MAVLink system id (1..254); also its mocap rigid-body id unless ``mocap_id`` is set."""
    endpoint: str
    """A MAVLink endpoint (``parse_endpoint``); vehicles may share one (routed by system id)."""
    mocap_id: int | None = None
    peer: str | None = None
    """``udpin`` only: the vehicle's source ``IP:PORT``; frames from any other address are
    dropped. Unset: the link locks to the first address that heartbeats with ``system_id``."""

    def __post_init__(self) -> None:
        if not 1 <= self.system_id <= 254:
            raise ConfigError(f"vehicle.system_id: must be in 1..254, got {self.system_id}")
        kind, _, _ = parse_endpoint(self.endpoint, "vehicle.endpoint")
        if self.peer is not None:
            if kind != "udpin":
                raise ConfigError(f"vehicle.peer: only for a udpin endpoint, not {kind}")
            parse_peer(self.peer, "vehicle.peer")

    @property
    def body_id(self) -> int:
        return self.system_id if self.mocap_id is None else self.mocap_id


@dataclass(frozen=True, slots=True)
class MocapSettings:
    """The motion-capture source and its frame transform to NED."""

    source: str = "udp"
    """"udp" (docs/mocap.md wire format, e.g. sitl-mock), "motioncapture" (libmotioncapture in
    a subprocess), or "none" (vehicle telemetry only)."""
    listen: str = "127.0.0.1:25000"
    """HOST:PORT the udp source is received on."""
    type: str = "vicon"
    """libmotioncapture system type (vicon, optitrack, qualisys, vrpn, ...)."""
    host: str = ""
    """libmotioncapture server address (its "hostname" option)."""
    options: dict[str, str] = field(default_factory=dict)
    """Further libmotioncapture options, e.g. {rate = "100", rigid_bodies = "..."} for "mock"."""
    body_names: dict[str, int] = field(default_factory=dict)
    """Rigid-body name -> id, for systems that name bodies (default: the name's digits)."""
    rotation: tuple[tuple[float, ...], ...] = ENU_TO_NED
    """3x3 rotation, mocap frame -> NED (rows are NED axes). Default: z-up ENU (VICON)."""
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """NED position of the mocap origin [m]: pos_ned = rotation @ pos_mocap + offset_m."""
    timeout_s: float = 0.1
    """A body older than this is stale: the state falls back to telemetry."""
    forward: str = "none"
    """Send each vehicle its mocap pose, in its own local frame: "vision_position_estimate",
    "odometry" or "none" (docs/autopilots.md)."""
    forward_rate_hz: float = 30.0

    def __post_init__(self) -> None:
        if self.forward not in MOCAP_FORWARDS:
            raise ConfigError(f"mocap.forward: must be one of {MOCAP_FORWARDS}, "
                              f"got {self.forward!r}")
        if not (math.isfinite(self.forward_rate_hz) and 0 < self.forward_rate_hz <= 200):
            raise ConfigError(f"mocap.forward_rate_hz: must be in (0, 200], "
                              f"got {self.forward_rate_hz}")
        if self.source not in MOCAP_SOURCES:
            raise ConfigError(f"mocap.source: must be one of {MOCAP_SOURCES}, got {self.source!r}")
        parse_host_port(self.listen, "mocap.listen", allow_zero=True)
        rows = [tuple(float(x) for x in row) for row in self.rotation]
        if len(rows) != 3 or any(len(r) != 3 for r in rows):
            raise ConfigError("mocap.rotation: must be a 3x3 matrix")
        if not all(math.isfinite(x) for row in rows for x in row):
            raise ConfigError("mocap.rotation: must be finite")
        gram = [[sum(a * b for a, b in zip(r1, r2, strict=True)) for r2 in rows] for r1 in rows]
        if any(abs(gram[i][j] - (i == j)) > 1e-6 for i in range(3) for j in range(3)):
            raise ConfigError("mocap.rotation: must be orthonormal (a rotation or reflection)")
        object.__setattr__(self, "rotation", tuple(rows))
        if len(self.offset_m) != 3:
            raise ConfigError("mocap.offset_m: must have 3 elements [north, east, down]")
        if not all(math.isfinite(x) for x in self.offset_m):
            raise ConfigError(f"mocap.offset_m: must be finite, got {self.offset_m}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ConfigError(f"mocap.timeout_s: must be > 0, got {self.timeout_s}")


@dataclass(frozen=True, slots=True)
class ZenohSettings:
    """Telemetry on Zenoh (docs/telemetry.md). The defaults (no ``[zenoh]`` table) publish on
    this machine only: a peer listening on :data:`DEFAULT_ZENOH_ENDPOINT`, no multicast, where
    ``drca-gcs dashboard`` and ``watch`` connect by default."""

    enabled: bool = True
    fleet: str = "lab"
    """Key-space segment: ``drca/<fleet>/...``."""
    mode: str = "peer"
    """"peer" (embedded, no router) or "client" (to the routers in ``connect``)."""
    connect: tuple[str, ...] = ()
    """Zenoh endpoints to connect to, e.g. ``tcp/router:7447`` (client mode needs one)."""
    listen: tuple[str, ...] = (DEFAULT_ZENOH_ENDPOINT,)
    """Zenoh endpoints to listen on, e.g. ``tcp/0.0.0.0:7447`` for the LAN (peer mode only;
    a client never listens). A port already in use is an error at start."""
    multicast_scouting: bool = False
    """Find peers and routers on the LAN by UDP multicast. Off: only ``connect`` endpoints
    and the peers that connect to ``listen``."""
    rate_hz: float = 20.0
    """Publication rate of every ``vehicle/<id>/state`` key [Hz]."""
    drca_rate_hz: float | None = None
    """Publication rate of every ``vehicle/<id>/drca`` key [Hz]; None: ``rate_hz``."""
    connect_timeout_s: float = 10.0
    """Client mode: the daemon fails at start if no router answers within this [s]."""
    auth: ZenohAuthSettings = field(default_factory=ZenohAuthSettings)
    """``[zenoh.auth]``: user/password, TLS client certificates, who may command
    (docs/service.md)."""

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client"):
            raise ConfigError(f"zenoh.mode: must be 'peer' or 'client', got {self.mode!r}")
        for name in ("rate_hz", "drca_rate_hz", "connect_timeout_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigError(f"zenoh.{name}: must be > 0, got {value}")
        for name in ("connect", "listen"):
            for i, endpoint in enumerate(getattr(self, name), 1):
                if not isinstance(endpoint, str) or not _ZENOH_ENDPOINT_RE.fullmatch(endpoint):
                    raise ConfigError(f"zenoh.{name}[{i}]: expected PROTOCOL/ADDRESS "
                                      f"(e.g. tcp/router:7447), got {endpoint!r}")
        if self.mode == "client" and not self.connect:
            raise ConfigError("zenoh.connect: client mode needs at least one router endpoint")
        if not _key_segment(self.fleet):
            raise ConfigError(f"zenoh.fleet: must be one key segment (no / * $ ? #), "
                              f"got {self.fleet!r}")


def _key_segment(text: object) -> bool:
    return isinstance(text, str) and bool(text) and not any(c in text for c in "/*$?#")


@dataclass(frozen=True, slots=True)
class ShardSettings:
    """``[shard]``: this daemon is one shard of a fleet larger than one MAVLink network
    (docs/sharding.md). It publishes its vehicles' states on ``drca/<fleet>/shard/<id>/states``
    every tick and avoids the vehicles of the other shards it hears there."""

    id: str | None = None
    """This shard's name (one key segment); None (no ``[shard]``): not sharded."""
    peers: tuple[str, ...] = ()
    """The other shards whose vehicles are avoided; empty: every shard of the fleet. States
    from any other shard are refused and counted."""
    forget_s: float = 30.0
    """A remote vehicle unheard of for this long stops being an obstacle [s]."""
    fleet: str | None = None
    """The key segment the shards of one fleet share: ``drca/<fleet>/shard/...``; None:
    ``[zenoh] fleet``. Shards whose vehicles reuse system ids need their own ``[zenoh] fleet``
    (telemetry ``vehicle/<id>`` keys, the service's commands) and one ``shard.fleet``."""

    def __post_init__(self) -> None:
        if self.fleet is not None and not _key_segment(self.fleet):
            raise ConfigError(f"shard.fleet: must be one key segment (no / * $ ? #), "
                              f"got {self.fleet!r}")
        if self.id is not None and not _key_segment(self.id):
            raise ConfigError(f"shard.id: must be one key segment (no / * $ ? #), "
                              f"got {self.id!r}")
        for i, peer in enumerate(self.peers, 1):
            if not _key_segment(peer) or peer == self.id:
                raise ConfigError(f"shard.peers[{i}]: must be another shard's id (one key "
                                  f"segment, not this shard's {self.id!r}), got {peer!r}")
        if self.peers and self.id is None:
            raise ConfigError("shard.peers: needs shard.id")
        if not (math.isfinite(self.forget_s) and self.forget_s > 0):
            raise ConfigError(f"shard.forget_s: must be > 0, got {self.forget_s}")

    @property
    def enabled(self) -> bool:
        return self.id is not None


@dataclass(frozen=True, slots=True)
class FleetSettings:
    """The fleet's local NED frame (docs/autopilots.md); mission coordinates are in it."""

    origin: tuple[float, float, float] | None = None
    """[lat_deg, lon_deg, alt_m AMSL] of the frame's origin. None: each vehicle's own local
    frame (or the mocap frame) is taken as the fleet frame, right only when they share an
    origin (sitl-mock, a mocap lab)."""
    start_tolerance_m: float = 1.0
    """Before arming, every vehicle must be this close (horizontally) to its mission start [m]."""
    telemetry_error_m: float = 0.0
    """How far a position from a vehicle's own telemetry (its GPS/EKF estimate, not mocap) may
    be from the truth [m]. DRCA keeps each pair apart by d_sep plus both vehicles' errors, so
    the *true* separation stays >= d_sep (docs/autopilots.md: 0.25 for PX4 SITL on GPS)."""
    velocity_bias_tau_s: float = 1.0
    """Time constant [s] of each vehicle's velocity bias: how far its reported velocity is from
    the rate of its own reported position (gcs.core.estimation.VelocityBias). DRCA flies on
    reported + bias, setpoints go out as setpoint - bias. 0: the reported velocity as it is."""

    def __post_init__(self) -> None:
        if self.origin is not None:
            if len(self.origin) != 3 or not all(math.isfinite(float(x)) for x in self.origin):
                raise ConfigError(f"fleet.origin: must be [lat_deg, lon_deg, alt_m], "
                                  f"got {self.origin!r}")
            lat, lon, _ = (float(x) for x in self.origin)
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise ConfigError(f"fleet.origin: latitude must be in -90..90 and longitude "
                                  f"in -180..180, got {self.origin!r}")
            object.__setattr__(self, "origin", (lat, lon, float(self.origin[2])))
        if not (math.isfinite(self.start_tolerance_m) and self.start_tolerance_m > 0):
            raise ConfigError(f"fleet.start_tolerance_m: must be > 0, "
                              f"got {self.start_tolerance_m}")


@dataclass(frozen=True, slots=True)
class Settings:
    """Everything the daemon needs."""

    vehicles: tuple[VehicleSettings, ...]
    drca: DrcaParams = field(default_factory=DrcaParams)
    mocap: MocapSettings = field(default_factory=MocapSettings)
    zenoh: ZenohSettings = field(default_factory=ZenohSettings)
    fleet: FleetSettings = field(default_factory=FleetSettings)
    shard: ShardSettings = field(default_factory=ShardSettings)
    gcs_system_id: int = 255
    command_path: str = "velocity"
    log_dir: Path = Path("logs")
    on_shutdown: str = "land"
    """SIGINT/SIGTERM: every vehicle holds, then "land" (default) or keeps holding ("hold")."""
    link_timeout_s: float = 3.0
    """No HEARTBEAT for this long: the link is lost."""
    telemetry_timeout_s: float = 0.3
    """LOCAL_POSITION_NED older than this is stale."""
    connect_timeout_s: float = 10.0
    """A vehicle silent this long at start: the mission fails before anything flies."""
    ready_timeout_s: float = 120.0
    """After the first heartbeat, how long a vehicle may take to be ready to arm (EKF origin,
    local position, pre-arm checks: ArduCopter needs about 40 s from boot)."""
    failsafe: str = "off"
    """The autopilots' own failsafe parameters (docs/autopilots.md): "check" reads them at
    connect and refuses to arm when one is not what a fleet needs; "set" first sets those and
    reads them back; "off" leaves them alone (sitl-mock)."""
    signing_key: str | None = None
    """Hex MAVLink 2 signing key (32 bytes), or None."""
    mission: Path | None = None
    """Mission flown when ``drca-gcs run`` is given none."""
    tick_source: str | None = None
    """What starts a control tick: "mocap" (a frame that updated a body, in the half period
    around each 1/rate_hz slot; the clock at the slot's end if none came) or "clock" (the slot's
    deadline). None: "mocap" when a mocap source is configured, else "clock"."""
    log_rotate_s: float = 600.0
    """``serve``: the flight log starts a new file (``NAME.1.mcap``, ``NAME.2.mcap``, ...) every
    this many seconds of loop time, each complete on its own (meta first); a file's chunk index
    stays in memory until it is closed, so this bounds the service's memory. ``run`` writes one
    file."""
    realtime_priority: int = 0
    """Linux SCHED_FIFO priority (1..99) for the daemon's thread; 0 leaves the default
    scheduler. Needs root or CAP_SYS_NICE; refused, it is a warning, not an error."""
    cpu_latency_us: int | None = None
    """Linux's CPU latency QoS request held while the daemon flies (``/dev/cpu_dma_latency``):
    no CPU enters an idle state slower than this to leave [us]; 0 keeps idle CPUs polling, so
    a tick starts on a CPU that is awake. None: no request. Needs write access to the device
    (root by default); refused, it is a warning, not an error."""

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise ConfigError("vehicle: at least one [[vehicle]] is required")
        ids = [v.system_id for v in self.vehicles]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"vehicle.system_id: duplicate ids in {ids}")
        if not 1 <= self.gcs_system_id <= 255 or self.gcs_system_id in ids:
            raise ConfigError(f"gcs.system_id: must be in 1..255 and not a vehicle's, "
                              f"got {self.gcs_system_id}")
        if self.command_path not in ("velocity", "acceleration"):
            raise ConfigError(f"gcs.command_path: must be 'velocity' or 'acceleration', "
                              f"got {self.command_path!r}")
        if self.failsafe not in FAILSAFE_MODES:
            raise ConfigError(f"gcs.failsafe: must be one of {FAILSAFE_MODES}, "
                              f"got {self.failsafe!r}")
        if self.tick_source not in (None, *TICK_SOURCES):
            raise ConfigError(f"gcs.tick_source: must be one of {TICK_SOURCES}, "
                              f"got {self.tick_source!r}")
        if self.on_shutdown not in SHUTDOWN_ACTIONS:
            raise ConfigError(f"gcs.on_shutdown: must be one of {SHUTDOWN_ACTIONS}")
        for name in ("link_timeout_s", "telemetry_timeout_s", "connect_timeout_s",
                     "ready_timeout_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"gcs.{name}: must be > 0, got {getattr(self, name)}")
        if not 0 <= self.realtime_priority <= 99:
            raise ConfigError(f"gcs.realtime_priority: must be in 0..99, got "
                              f"{self.realtime_priority}")
        if self.cpu_latency_us is not None and not 0 <= self.cpu_latency_us <= 1_000_000:
            raise ConfigError(f"gcs.cpu_latency_us: must be in 0..1000000, got "
                              f"{self.cpu_latency_us}")
        if self.shard.enabled and not self.zenoh.enabled:
            raise ConfigError("shard.id: a shard talks to the others on Zenoh: needs "
                              "[zenoh] enabled = true")
        if self.signing_key is not None:
            try:
                key = bytes.fromhex(self.signing_key)
            except ValueError as exc:
                raise ConfigError("gcs.signing_key: must be hex") from exc
            if len(key) != 32:
                raise ConfigError(f"gcs.signing_key: must be 32 bytes, got {len(key)}")

    def vehicle_ids(self) -> list[int]:
        return [v.system_id for v in self.vehicles]

    @property
    def ticks_on_mocap(self) -> bool:
        """The loop's ticks start on mocap frames (``tick_source``, resolved)."""
        if self.tick_source is None:
            return self.mocap.source != "none"
        return self.tick_source == "mocap"


#: Bounds of numbers, by ``table.key`` (an array's or a table's entries share their key's).
RANGES: dict[str, Range] = {
    "gcs.system_id": Range(1, 255),
    "gcs.rate_hz": Range(0, 1000, lo_open=True),
    "gcs.link_timeout_s": Range(0, 3600, lo_open=True),
    "gcs.telemetry_timeout_s": Range(0, 3600, lo_open=True),
    "gcs.connect_timeout_s": Range(0, 3600, lo_open=True),
    "gcs.realtime_priority": Range(0, 99),
    "gcs.cpu_latency_us": Range(0, 1_000_000),
    "gcs.ready_timeout_s": Range(0, 3600, lo_open=True),
    "gcs.log_rotate_s": Range(10, 86400),
    "fleet.start_tolerance_m": Range(0, 1000, lo_open=True),
    "fleet.telemetry_error_m": Range(0, 10),
    "fleet.velocity_bias_tau_s": Range(0, 60),
    "vehicle.system_id": Range(1, 254),
    "vehicle.mocap_id": Range(1, 65535),
    "mocap.body_names": Range(1, 65535),
    "mocap.rotation": Range(-1, 1),
    "mocap.offset_m": Range(-1e6, 1e6),
    "mocap.timeout_s": Range(0, 60, lo_open=True),
    "zenoh.rate_hz": Range(0, 1000, lo_open=True),
    "zenoh.drca_rate_hz": Range(0, 1000, lo_open=True),
    "zenoh.connect_timeout_s": Range(0, 3600, lo_open=True),
    "drca.rate_hz": Range(0, 1000, lo_open=True),
    "drca.dt_s": Range(0, 60, lo_open=True),
    "drca.accel_tau_s": Range(0, 60, lo_open=True),
    "geofence.margin_m": Range(0, None),
    "shard.forget_s": Range(0, 3600, lo_open=True),
}
MAX_CONFIG_BYTES = 1 << 20
"""A config file larger than this (1 MiB) is refused before it is parsed."""

#: [gcs] keys whose Settings field has another name; ``rate_hz`` goes to ``drca.rate_hz``.
_GCS_RENAMES = {"system_id": "gcs_system_id"}
_DRCA_FROM_GCS = "rate_hz"

#: A config's DRCA where its ``[drca]`` names no ``maneuver``: the barrier maneuver (docs/drca.md)
#: with its hypotheses set from PX4's measured velocity response, the slowest measured
#: (t63 0.97-1.37 s, peak 1.33-1.45 m/s^2): braking 0.8 m/s^2 after a 1 s lag, the velocity
#: loop's time constant 1 s in the additive command and as the barrier's approach time constant
#: (a closing pair slows before the boundary, not at it), and the sensing radius those ask for
#: (gamma > d_sep + margin + 2 s_max (s_max/brake + lag + tick): 8.16 m at d_sep 1.5). Keys
#: ``[drca]`` gives override these; ``maneuver = "all_turn_left"`` flies the thesis's DRCA on
#: DrcaParams' own (thesis Table 6.1) defaults. ``drca-gcs sim`` keeps the thesis's.
DAEMON_DRCA: dict[str, Any] = {"maneuver": "barrier", "barrier_brake_m_s2": 0.8,
                               "barrier_lag_s": 1.0, "vel_tau_s": 1.0, "barrier_approach_s": 1.0,
                               "gamma_m": 9.0}


def _sub_tables() -> dict[str, type]:
    """Settings fields that are their own TOML table (``[mocap]``, ``[zenoh]``, ...)."""
    hints = typing.get_type_hints(Settings)
    return {f.name: hints[f.name] for f in dataclasses.fields(Settings)
            if dataclasses.is_dataclass(hints[f.name]) and f.name != "drca"}


def load_settings(path: str | Path) -> Settings:
    """Read and check a TOML config; every error is one line naming the file and the full key.

    Everything is checked before anything opens a socket or a file: the schema (type, range,
    finiteness of every key), uniqueness of system and mocap ids, and that ``gcs.log_dir`` can be
    created and written. Relative paths resolve against the config file's directory.
    """
    path = Path(path)
    try:
        return _load(path)
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if message.startswith(f"{path}:") else f"{path}: {message}") \
            from exc


def _load(path: Path) -> Settings:
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError as exc:
        raise ConfigError("no such config file") from exc
    except OSError as exc:
        raise ConfigError(f"cannot read config file: {exc.strerror or exc}") from exc
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file larger than {MAX_CONFIG_BYTES} bytes")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {raw[exc.start]:#04x} at offset "
                          f"{exc.start})") from exc
    except RecursionError as exc:
        raise ConfigError("arrays or tables nested too deep") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}".replace("\n", " ")) from exc
    except ValueError as exc:  # an integer of more than sys.get_int_max_str_digits() digits
        raise ConfigError("invalid TOML: an integer too long to convert") from exc
    settings = _build(data, path.parent)
    _check_writable_dir(settings.log_dir, "gcs.log_dir")
    return settings


def _build(data: dict[str, Any], base_dir: Path) -> Settings:
    subs = _sub_tables()
    known = {"gcs", "vehicle", "drca", "geofence", *subs}
    for key in data:
        if key not in known:
            raise ConfigError(f"{key}: unknown table (known: {', '.join(sorted(known))})")
    kw: dict[str, Any] = {"base_dir": base_dir, "ranges": RANGES}
    gcs = table(data.get("gcs", {}), "gcs")
    settings_kw = _gcs_kwargs(gcs, base_dir)
    vehicles_raw = data.get("vehicle", [])
    if not isinstance(vehicles_raw, list):
        raise ConfigError(f"vehicle: must be an array of tables ([[vehicle]]), "
                          f"got {show(vehicles_raw)}")
    vehicles = tuple(_make(VehicleSettings, t, f"vehicle[{i + 1}]", "vehicle", kw)
                     for i, t in enumerate(vehicles_raw))
    _check_unique(vehicles)
    for name, cls in subs.items():
        if name in data:
            settings_kw[name] = _make(cls, data[name], name, name, kw)
    drca = build(DrcaParams, data.get("drca", {}), "drca", rule_prefix="drca",
                 skip=frozenset({"geofence"}), **kw)
    if _DRCA_FROM_GCS in gcs:
        drca[_DRCA_FROM_GCS] = convert(gcs[_DRCA_FROM_GCS], float, f"gcs.{_DRCA_FROM_GCS}",
                                       RANGES[f"gcs.{_DRCA_FROM_GCS}"], base_dir)
    if "geofence" in data:
        drca["geofence"] = _make(Geofence, data["geofence"], "geofence", "geofence", kw)
    base = DAEMON_DRCA if drca.get("maneuver", DAEMON_DRCA["maneuver"]) == "barrier" else {}
    try:
        settings_kw["drca"] = DrcaParams(**{**base, **drca})
    except ParamError as exc:
        raise ConfigError(f"drca.{exc}") from exc
    settings: Settings = _construct(Settings, "gcs", "gcs", vehicles=vehicles, **settings_kw)
    return settings


def _gcs_kwargs(gcs: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """[gcs] keys -> Settings keyword arguments (the scalar fields of Settings)."""
    subs = _sub_tables()
    fields = {_toml_name(f.name): f.name for f in dataclasses.fields(Settings)
              if f.name not in subs and f.name not in ("vehicles", "drca")}
    fields[_DRCA_FROM_GCS] = ""
    hints = typing.get_type_hints(Settings)
    out: dict[str, Any] = {}
    for key, value in gcs.items():
        if key not in fields:
            raise ConfigError(f"gcs.{key}: unknown key (known: {', '.join(sorted(fields))})")
        if fields[key]:
            out[fields[key]] = convert(value, hints[fields[key]], f"gcs.{key}",
                                       RANGES.get(f"gcs.{key}"), base_dir)
    return out


def _toml_name(field_name: str) -> str:
    return next((k for k, v in _GCS_RENAMES.items() if v == field_name), field_name)


def _make(cls: type, data: object, prefix: str, rule_prefix: str, kw: dict[str, Any]) -> Any:
    return _construct(cls, prefix, rule_prefix, **build(cls, data, prefix, rule_prefix=rule_prefix,
                                                        **kw))


def _construct(cls: type, prefix: str, rule_prefix: str, **values: Any) -> Any:
    """``cls(**values)``; its own checks' messages (``vehicle.endpoint: ...``) get ``prefix``."""
    try:
        return cls(**values)
    except ParamError as exc:
        raise ConfigError(str(exc) if exc.param.startswith(rule_prefix) else
                          f"{prefix}.{exc}") from exc
    except ConfigError as exc:
        message = str(exc)
        if message.startswith(f"{rule_prefix}.") and prefix != rule_prefix:
            message = prefix + message[len(rule_prefix):]
        raise ConfigError(message) from exc


def _check_unique(vehicles: tuple[VehicleSettings, ...]) -> None:
    """System ids and mocap body ids are each one vehicle's (full key of the second holder)."""
    seen_sys: dict[int, int] = {}
    seen_body: dict[int, int] = {}
    for i, v in enumerate(vehicles, 1):
        if v.system_id in seen_sys:
            raise ConfigError(f"vehicle[{i}].system_id: {v.system_id} is also "
                              f"vehicle[{seen_sys[v.system_id]}]'s")
        seen_sys[v.system_id] = i
        if v.body_id in seen_body:
            key = "mocap_id" if v.mocap_id is not None else "system_id"
            raise ConfigError(f"vehicle[{i}].{key}: mocap body {v.body_id} is also "
                              f"vehicle[{seen_body[v.body_id]}]'s")
        seen_body[v.body_id] = i


def _check_writable_dir(directory: Path, key: str) -> None:
    """``directory`` exists as a writable directory, or can be created (nothing is created)."""
    try:
        _probe_dir(directory, key)
    except OSError as exc:  # e.g. a name too long to stat
        raise ConfigError(f"{key}: {exc.strerror or exc}: {show(str(directory))}") from exc


def _probe_dir(directory: Path, key: str) -> None:
    probe = Path(os.path.abspath(directory))
    while not probe.exists():
        if probe.is_symlink() or probe.parent == probe:
            raise ConfigError(f"{key}: {directory} cannot be created")
        probe = probe.parent
    if not probe.is_dir():
        what = "is not a directory" if probe == Path(os.path.abspath(directory)) \
            else f"cannot be created ({probe} is not a directory)"
        raise ConfigError(f"{key}: {directory} {what}")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}: {directory} is not writable ({probe})")
