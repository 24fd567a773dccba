"""sitl_mock settings: frozen dataclasses, validated on construction (ValueError names the field).

Ports: vehicle with system id ``s`` binds ``base_port + s - 1`` (PX4's instance numbering,
instance = sysid - 1); with ``gcs_per_vehicle`` it pushes telemetry to ``gcs_port + s - 1``,
otherwise every vehicle pushes to ``gcs_port``. See docs/sitl_mock.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from drca_common.dynamics import QuadParams

FLAVOURS = ("px4", "ardupilot")
VELOCITY_BUGS = ("negate", "negate-xy", "swap-xy", "zero")
"""Corruptions of the *reported* velocity (LOCAL_POSITION_NED, GLOBAL_POSITION_INT)."""
SENSORS = ("gyro", "accel", "mag", "baro", "gps")


def _check(ok: bool, name: str, rule: str, value: object) -> None:
    if not ok:
        raise ValueError(f"{name} {rule}, got {value!r}")


@dataclass(frozen=True, slots=True)
class LinkFaults:
    """Faults injected on one vehicle's UDP link (both directions unless stated)."""

    loss: float = 0.0
    """Probability that a datagram is dropped, per datagram and direction [0..1)."""
    latency_s: float = 0.0
    """Added one-way latency, each direction [s]."""
    command_delay_s: float = 0.0
    """Extra delay on datagrams from the GCS to the vehicle only [s] (the thesis's 0-3 s study)."""

    def __post_init__(self) -> None:
        _check(0.0 <= self.loss < 1.0, "loss", "must be in [0, 1)", self.loss)
        _check(0.0 <= self.latency_s <= 10.0, "latency_s", "must be in [0, 10] s", self.latency_s)
        _check(0.0 <= self.command_delay_s <= 10.0, "command_delay_s", "must be in [0, 10] s",
               self.command_delay_s)


@dataclass(frozen=True, slots=True)
class SensorFault:
    """A sensor that fails at a given time (health bit cleared; the vehicle lands and disarms)."""

    sensor: str
    """One of SENSORS."""
    at_s: float = 0.0
    """Simulation time of the failure [s]."""

    def __post_init__(self) -> None:
        _check(self.sensor in SENSORS, "sensor", f"must be one of {SENSORS}", self.sensor)
        _check(math.isfinite(self.at_s) and self.at_s >= 0, "at_s", "must be >= 0", self.at_s)


@dataclass(frozen=True, slots=True)
class VehicleConfig:
    """One simulated vehicle."""

    sys_id: int
    """MAVLink system id (1..250); also selects the port."""
    flavour: str = "px4"
    """Autopilot flavour: "px4" or "ardupilot"."""
    start_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Start position [m; NED]; down < 0 starts airborne, armed and holding."""
    faults: LinkFaults = field(default_factory=LinkFaults)
    velocity_bug: str | None = None
    """None or one of VELOCITY_BUGS."""
    heading_error_deg: float = 0.0
    """The estimator's heading is off by this [deg, positive clockwise seen from above]: the
    vehicle's estimated (and reported) horizontal velocity is its true one turned by it, and it
    flies a velocity setpoint in its estimate's terms (true velocity: the setpoint turned
    back). Its position stays true. PX4 SIH on GPS: 20-40 deg (docs/autopilots.md)."""
    sensor_fault: SensorFault | None = None
    params: tuple[tuple[str, float], ...] = ()
    """Parameter overrides (name, value), applied at boot."""
    ideal: bool = False
    """True: today's instant vehicle (ready at boot, streams from boot, one shared frame, fast
    response); False: the measured behaviour of the real autopilot (flavour.Realism)."""
    ekf_warmup_s: float | None = None
    """Realistic: seconds from boot to the estimator's origin (ArduPilot; PX4: to ready to arm);
    None: the measured default (flavour.Realism)."""

    def __post_init__(self) -> None:
        _check(1 <= self.sys_id <= 250, "sys_id", "must be in 1..250", self.sys_id)
        _check(self.ekf_warmup_s is None or (math.isfinite(self.ekf_warmup_s)
                                             and 0.0 <= self.ekf_warmup_s <= 600.0),
               "ekf_warmup_s", "must be in [0, 600] s", self.ekf_warmup_s)
        _check(self.flavour in FLAVOURS, "flavour", f"must be one of {FLAVOURS}", self.flavour)
        _check(len(self.start_ned_m) == 3 and all(math.isfinite(x) for x in self.start_ned_m),
               "start_ned_m", "must be 3 finite numbers", self.start_ned_m)
        _check(self.velocity_bug is None or self.velocity_bug in VELOCITY_BUGS, "velocity_bug",
               f"must be one of {VELOCITY_BUGS}", self.velocity_bug)
        _check(math.isfinite(self.heading_error_deg) and abs(self.heading_error_deg) <= 180.0,
               "heading_error_deg", "must be in [-180, 180]", self.heading_error_deg)


@dataclass(frozen=True, slots=True)
class HomeGeo:
    """Geodetic position of the shared local NED origin (flat-earth conversion)."""

    lat_deg: float = 47.397742
    """Latitude [deg] (default: PX4 SITL's Zurich home)."""
    lon_deg: float = 8.545594
    """Longitude [deg]."""
    alt_amsl_m: float = 488.0
    """Altitude of the ground (down = 0) above mean sea level [m]."""

    def __post_init__(self) -> None:
        _check(-85.0 <= self.lat_deg <= 85.0, "lat_deg", "must be in [-85, 85]", self.lat_deg)
        _check(-180.0 <= self.lon_deg <= 180.0, "lon_deg", "must be in [-180, 180]",
               self.lon_deg)
        _check(math.isfinite(self.alt_amsl_m), "alt_amsl_m", "must be finite", self.alt_amsl_m)


@dataclass(frozen=True, slots=True)
class MocapConfig:
    """Motion-capture emulator (docs/mocap.md)."""

    target: tuple[str, int]
    """(host, port) the frames are sent to."""
    rate_hz: float = 100.0
    """Frame rate [Hz]."""
    latency_s: float = 0.010
    """Delay from capture to send [s] (the seed's VICON: about 10 ms)."""
    noise_std_m: float = 0.0005
    """Standard deviation of Gaussian position noise per axis [m]."""
    drop_prob: float = 0.0
    """Probability that a whole frame is dropped [0..1)."""
    origin_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """NED position of the mocap origin [m] (the ground station's mocap.offset_m)."""
    yaw_deg: float = 0.0
    """Mocap axes = ENU axes turned by yaw about z [deg, counter-clockwise from above]."""
    seed: int = 0
    """Seed of the noise and drop generator."""

    def __post_init__(self) -> None:
        _check(0 < self.target[1] < 65536, "mocap port", "must be in 1..65535", self.target[1])
        _check(1.0 <= self.rate_hz <= 1000.0, "rate_hz", "must be in [1, 1000]", self.rate_hz)
        _check(0.0 <= self.latency_s <= 1.0, "latency_s", "must be in [0, 1] s", self.latency_s)
        _check(0.0 <= self.noise_std_m <= 1.0, "noise_std_m", "must be in [0, 1] m",
               self.noise_std_m)
        _check(0.0 <= self.drop_prob < 1.0, "drop_prob", "must be in [0, 1)", self.drop_prob)
        _check(len(self.origin_ned_m) == 3 and all(math.isfinite(x) for x in self.origin_ned_m),
               "origin_ned_m", "must be 3 finite numbers", self.origin_ned_m)


@dataclass(frozen=True, slots=True)
class ServerConfig:
    """The whole simulator."""

    vehicles: tuple[VehicleConfig, ...]
    host: str = "127.0.0.1"
    """Address the vehicle sockets bind to."""
    base_port: int = 18570
    """Vehicle s binds base_port + s - 1; 0 binds every vehicle to a free port (tests)."""
    gcs: tuple[str, int] | None = ("127.0.0.1", 14540)
    """Where telemetry is pushed from the start (PX4 SITL style); None: only to peers heard."""
    gcs_per_vehicle: bool = True
    """True: vehicle s pushes to gcs port + s - 1 (PX4 14540+i); False: all to the gcs port."""
    signing_key: bytes | None = None
    """32-byte MAVLink 2 signing key; with it, unsigned or badly signed messages are refused."""
    tick_hz: float = 100.0
    """Physics and telemetry scheduling rate [Hz]; also the highest message rate."""
    speedup: float = 1.0
    """Simulation seconds per wall-clock second."""
    home: HomeGeo = field(default_factory=HomeGeo)
    mocap: MocapConfig | None = None
    quad: QuadParams = field(default_factory=QuadParams)
    seed: int = 0
    """Seed of the link-fault generators."""
    truth_log: str | None = None
    """Write every tick's true positions here (drca_common/truth_log.py); None: no file."""

    def __post_init__(self) -> None:
        _check(len(self.vehicles) >= 1, "vehicles", "must not be empty", len(self.vehicles))
        ids = [v.sys_id for v in self.vehicles]
        _check(len(set(ids)) == len(ids), "vehicles", "must have distinct sys_id", ids)
        _check(self.base_port == 0 or (1 <= self.base_port + min(ids) - 1
                                       and self.base_port + max(ids) - 1 <= 65535), "base_port",
               "must be 0 or keep every vehicle port in 1..65535", self.base_port)
        _check(self.signing_key is None or len(self.signing_key) == 32, "signing_key",
               "must be 32 bytes", self.signing_key)
        _check(10.0 <= self.tick_hz <= 1000.0, "tick_hz", "must be in [10, 1000]", self.tick_hz)
        _check(0.1 <= self.speedup <= 100.0, "speedup", "must be in [0.1, 100]", self.speedup)
        if self.gcs is not None:
            last = self.gcs[1] + (max(ids) - 1 if self.gcs_per_vehicle else 0)
            _check(0 < self.gcs[1] and last <= 65535, "gcs port", "must keep every target in "
                   "1..65535", self.gcs[1])
            self._check_no_overlap(ids)

    def _check_no_overlap(self, ids: list[int]) -> None:
        """A vehicle must not push telemetry into another vehicle's own port."""
        if self.base_port == 0 or self.gcs is None or self.gcs[0] != self.host:
            return
        own = {self.vehicle_port(s) for s in ids}
        targets = {self.gcs_target(s)[1] for s in ids}  # type: ignore[index]
        clash = sorted(own & targets)
        _check(not clash, "gcs port", f"overlaps the vehicle ports (e.g. {clash[:1]}); "
               "choose another base_port or gcs port", self.gcs[1])

    def vehicle_port(self, sys_id: int) -> int:
        """UDP port vehicle sys_id binds (0: any free port)."""
        return 0 if self.base_port == 0 else self.base_port + sys_id - 1

    def gcs_target(self, sys_id: int) -> tuple[str, int] | None:
        """Where vehicle sys_id pushes telemetry from the start, or None."""
        if self.gcs is None:
            return None
        return (self.gcs[0], self.gcs[1] + (sys_id - 1 if self.gcs_per_vehicle else 0))
