"""Daemon settings: frozen dataclasses read from a TOML file (docs/config.md, example in config/).

Unknown keys are errors naming the file, the table and the key; every value is checked in
``__post_init__`` with the rule it broke.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.core.params import DrcaParams, Geofence, ParamError, params_from_mapping
from gcs.errors import ConfigError

#: mocap frame (x east, y north, z up: VICON-style ENU) -> NED.
ENU_TO_NED = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
MOCAP_SOURCES = ("udp", "motioncapture", "none")
MOCAP_FORWARDS = ("vision_position_estimate", "odometry", "none")
SHUTDOWN_ACTIONS = ("land", "hold")
FAILSAFE_MODES = ("off", "check", "set")


def parse_endpoint(text: str, what: str) -> tuple[str, str, int]:
    """``udpout:HOST:PORT`` (we send first) or ``udpin:HOST:PORT`` (we listen) -> parts."""
    mode, _, rest = text.partition(":")
    host, _, port = rest.rpartition(":")
    if mode not in ("udpin", "udpout") or not host or not port.isdigit() \
            or not 0 < int(port) < 65536:
        raise ConfigError(f"{what}: expected udpout:HOST:PORT or udpin:HOST:PORT, got {text!r}")
    return mode, host, int(port)


@dataclass(frozen=True, slots=True)
class VehicleSettings:
    """One MAVLink vehicle."""

    system_id: int
    """MAVLink system id (1..254); also its mocap rigid-body id unless ``mocap_id`` is set."""
    endpoint: str
    """``udpout:HOST:PORT`` (the vehicle listens there, e.g. sitl-mock) or ``udpin:HOST:PORT``."""
    mocap_id: int | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.system_id <= 254:
            raise ConfigError(f"vehicle.system_id: must be in 1..254, got {self.system_id}")
        parse_endpoint(self.endpoint, f"vehicle {self.system_id} endpoint")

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
        rows = [tuple(float(x) for x in row) for row in self.rotation]
        if len(rows) != 3 or any(len(r) != 3 for r in rows):
            raise ConfigError("mocap.rotation: must be a 3x3 matrix")
        gram = [[sum(a * b for a, b in zip(r1, r2, strict=True)) for r2 in rows] for r1 in rows]
        if any(abs(gram[i][j] - (i == j)) > 1e-6 for i in range(3) for j in range(3)):
            raise ConfigError("mocap.rotation: must be orthonormal (a rotation or reflection)")
        object.__setattr__(self, "rotation", tuple(rows))
        if len(self.offset_m) != 3:
            raise ConfigError("mocap.offset_m: must have 3 elements [north, east, down]")
        if self.timeout_s <= 0:
            raise ConfigError(f"mocap.timeout_s: must be > 0, got {self.timeout_s}")


@dataclass(frozen=True, slots=True)
class ZenohSettings:
    """Telemetry on Zenoh (docs/telemetry.md)."""

    enabled: bool = False
    fleet: str = "lab"
    """Key-space segment: ``drca/<fleet>/...``."""
    mode: str = "peer"
    """"peer" (embedded, no router) or "client" (to the routers in ``connect``)."""
    connect: tuple[str, ...] = ()
    """Zenoh endpoints to connect to, e.g. ``tcp/router:7447`` (client mode needs one)."""
    listen: tuple[str, ...] = ()
    """Zenoh endpoints to listen on, e.g. ``tcp/0.0.0.0:7447`` (peer mode)."""
    multicast_scouting: bool = True
    """Find peers and routers on the LAN by UDP multicast. Off: only ``connect`` endpoints."""
    rate_hz: float = 20.0
    """Publication rate of every ``vehicle/<id>/state`` key [Hz]."""
    drca_rate_hz: float | None = None
    """Publication rate of every ``vehicle/<id>/drca`` key [Hz]; None: ``rate_hz``."""
    connect_timeout_s: float = 10.0
    """Client mode: the daemon fails at start if no router answers within this [s]."""

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client"):
            raise ConfigError(f"zenoh.mode: must be 'peer' or 'client', got {self.mode!r}")
        for name in ("rate_hz", "drca_rate_hz", "connect_timeout_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigError(f"zenoh.{name}: must be > 0, got {value}")
        if self.mode == "client" and not self.connect:
            raise ConfigError("zenoh.connect: client mode needs at least one router endpoint")
        if not self.fleet or any(c in self.fleet for c in "/*$?#"):
            raise ConfigError(f"zenoh.fleet: must be one key segment (no / * $ ? #), "
                              f"got {self.fleet!r}")


@dataclass(frozen=True, slots=True)
class FleetSettings:
    """The fleet's local NED frame (docs/autopilots.md); mission coordinates are in it."""

    origin: tuple[float, float, float] | None = None
    """[lat_deg, lon_deg, alt_m AMSL] of the frame's origin. None: each vehicle's own local
    frame (or the mocap frame) is taken as the fleet frame, right only when they share an
    origin (sitl-mock, a mocap lab)."""
    start_tolerance_m: float = 1.0
    """Before arming, every vehicle must be this close (horizontally) to its mission start [m]."""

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
    realtime_priority: int = 0
    """Linux SCHED_FIFO priority (1..99) for the daemon's thread; 0 leaves the default
    scheduler. Needs root or CAP_SYS_NICE; refused, it is a warning, not an error."""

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
        if self.on_shutdown not in SHUTDOWN_ACTIONS:
            raise ConfigError(f"gcs.on_shutdown: must be one of {SHUTDOWN_ACTIONS}")
        for name in ("link_timeout_s", "telemetry_timeout_s", "connect_timeout_s",
                     "ready_timeout_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"gcs.{name}: must be > 0, got {getattr(self, name)}")
        if not 0 <= self.realtime_priority <= 99:
            raise ConfigError(f"gcs.realtime_priority: must be in 0..99, got "
                              f"{self.realtime_priority}")
        if self.signing_key is not None:
            try:
                key = bytes.fromhex(self.signing_key)
            except ValueError as exc:
                raise ConfigError("gcs.signing_key: must be hex") from exc
            if len(key) != 32:
                raise ConfigError(f"gcs.signing_key: must be 32 bytes, got {len(key)}")

    def vehicle_ids(self) -> list[int]:
        return [v.system_id for v in self.vehicles]


_GCS_KEYS = {"system_id": "gcs_system_id", "command_path": "command_path", "log_dir": "log_dir",
             "on_shutdown": "on_shutdown", "link_timeout_s": "link_timeout_s",
             "telemetry_timeout_s": "telemetry_timeout_s",
             "connect_timeout_s": "connect_timeout_s", "signing_key": "signing_key",
             "ready_timeout_s": "ready_timeout_s", "failsafe": "failsafe",
             "mission": "mission", "realtime_priority": "realtime_priority",
             "rate_hz": None}
_TOP_KEYS = {"gcs", "vehicle", "mocap", "drca", "geofence", "zenoh", "fleet"}


def _only(table: dict[str, Any], known: set[str], where: str, path: Path) -> None:
    for key in table:
        if key not in known:
            raise ConfigError(f"{path}: [{where}] unknown key {key!r} "
                              f"(known: {', '.join(sorted(known))})")


def _fields(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def load_settings(path: str | Path) -> Settings:
    """Read and check a TOML config; every error names the file and the key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: no such config file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    try:
        return _build(data, path)
    except (ConfigError, ParamError) as exc:
        message = str(exc)
        raise ConfigError(message if message.startswith(str(path)) else f"{path}: {message}") \
            from exc
    except TypeError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def _build(data: dict[str, Any], path: Path) -> Settings:
    _only(data, _TOP_KEYS, "top level", path)
    gcs = data.get("gcs", {})
    _only(gcs, set(_GCS_KEYS), "gcs", path)
    vehicles = []
    for i, table in enumerate(data.get("vehicle", [])):
        _only(table, _fields(VehicleSettings), f"vehicle #{i + 1}", path)
        vehicles.append(VehicleSettings(**table))
    mocap = data.get("mocap", {})
    _only(mocap, _fields(MocapSettings), "mocap", path)
    zenoh = data.get("zenoh", {})
    _only(zenoh, _fields(ZenohSettings), "zenoh", path)
    fleet = data.get("fleet", {})
    _only(fleet, _fields(FleetSettings), "fleet", path)
    if "origin" in fleet:
        fleet = {**fleet, "origin": tuple(fleet["origin"])}
    drca_table = dict(data.get("drca", {}))
    if "rate_hz" in gcs:
        drca_table["rate_hz"] = gcs["rate_hz"]
    params = params_from_mapping(drca_table)
    if "geofence" in data:
        _only(data["geofence"], _fields(Geofence), "geofence", path)
        params = dataclasses.replace(params, geofence=Geofence(**data["geofence"]))
    kwargs = {_GCS_KEYS[k]: v for k, v in gcs.items() if _GCS_KEYS[k] is not None}
    for key in ("log_dir", "mission"):
        if key in kwargs:
            kwargs[key] = Path(kwargs[key])   # relative to the working directory
    mocap_kw = {k: (tuple(map(tuple, v)) if k == "rotation" else tuple(v) if k == "offset_m"
                    else v) for k, v in mocap.items()}
    zenoh_kw = {k: (tuple(v) if k in ("connect", "listen") else v) for k, v in zenoh.items()}
    return Settings(vehicles=tuple(vehicles), drca=params, mocap=MocapSettings(**mocap_kw),
                    zenoh=ZenohSettings(**zenoh_kw), fleet=FleetSettings(**fleet), **kwargs)
