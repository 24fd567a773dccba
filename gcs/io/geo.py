"""One fleet frame from many vehicle frames (docs/autopilots.md): geodesy by pymap3d.

Every GPS autopilot (ArduPilot, PX4) reports LOCAL_POSITION_NED in its own frame, whose origin is
its EKF origin (GPS_GLOBAL_ORIGIN: where it booted). The fleet frame is the local NED frame at
``[fleet] origin``. A vehicle frame maps into it by a rigid transform: pos_fleet = offset + R pos,
with ``offset`` the vehicle origin's NED position in the fleet frame and ``R`` the rotation
between the two tangent planes (identity to 1e-6 over a field, computed anyway).

Heights are each vehicle's own: down is measured from where it stood on the ground before
arming (``ground_down_m``, its local z then), so the mission's ground (down = 0) is every
vehicle's ground even where the field is not level, and an EKF origin altitude that is off (PX4 on
GPS + baro: local z -0.5 to -1.0 m on the ground, measured) does not fly it a metre too low. Only
the horizontal part of the transform uses the altitudes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pymap3d


@dataclass(frozen=True, eq=False)
class VehicleFrame:
    """Vehicle local NED -> fleet NED, horizontally; down passes through."""

    offset_ne_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """(2,) the vehicle origin's (north, east) in the fleet frame [m]."""
    rot_ne: np.ndarray = field(default_factory=lambda: np.eye(2))
    """(2, 2) rotation of horizontal vectors, vehicle NED -> fleet NED."""

    @property
    def identity(self) -> bool:
        return not self.offset_ne_m.any() and bool((self.rot_ne == np.eye(2)).all())


IDENTITY = VehicleFrame()


def frame_between(vehicle_origin: tuple[float, float, float],
                  fleet_origin: tuple[float, float, float]) -> VehicleFrame:
    """The transform from the local NED frame at ``vehicle_origin`` to the one at
    ``fleet_origin`` (both [lat_deg, lon_deg, alt_m AMSL])."""
    lat0, lon0, alt0 = fleet_origin
    offset = np.array(pymap3d.geodetic2ned(*vehicle_origin, lat0, lon0, alt0))
    cols = []
    for unit in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
        geo = pymap3d.ned2geodetic(*unit, *vehicle_origin)
        cols.append(np.array(pymap3d.geodetic2ned(*geo, lat0, lon0, alt0))[:2] - offset[:2])
    rot = np.column_stack(cols)
    u, _, vt = np.linalg.svd(rot)          # nearest rotation (drop the 1e-7 scale error)
    return VehicleFrame(offset_ne_m=offset[:2], rot_ne=u @ vt)


def fleet_ned_of(lat_deg: float, lon_deg: float, alt_m: float,
                 fleet_origin: tuple[float, float, float]) -> np.ndarray:
    """(3,) NED position [m] of a geodetic point in the fleet frame."""
    return np.array(pymap3d.geodetic2ned(lat_deg, lon_deg, alt_m, *fleet_origin))


def geodetic_of(ned_m: tuple[float, float, float],
                fleet_origin: tuple[float, float, float]) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of a fleet-frame NED point (e.g. where to boot a SITL)."""
    lat, lon, alt = pymap3d.ned2geodetic(*ned_m, *fleet_origin)
    return float(lat), float(lon), float(alt)


def to_fleet(frames_off: np.ndarray, frames_rot: np.ndarray, ground_down_m: np.ndarray,
             pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorized: (N, 2) offsets, (N, 2, 2) rotations, (N,) ground heights, (N, 3) positions
    and velocities in each vehicle's frame -> the same in the fleet frame."""
    pos, vel = pos_ned_m.copy(), vel_ned_m_s.copy()
    pos[:, :2] = frames_off + np.einsum("nij,nj->ni", frames_rot, pos_ned_m[:, :2])
    pos[:, 2] -= ground_down_m
    vel[:, :2] = np.einsum("nij,nj->ni", frames_rot, vel_ned_m_s[:, :2])
    return pos, vel


def into_vehicles(frames_rot: np.ndarray, fleet_ned: np.ndarray) -> np.ndarray:
    """Vectorized: (N, 2, 2) rotations (vehicle -> fleet, as :func:`to_fleet`'s) and (N, 3)
    vectors in the fleet frame -> each in its vehicle's own frame (rotation only: velocities,
    accelerations); down passes through."""
    own = fleet_ned.copy()
    own[:, :2] = np.einsum("nij,nj->ni", np.swapaxes(frames_rot, 1, 2), fleet_ned[:, :2])
    return own
