"""Foxglove views of a tick: the 3-D scene of one vehicle, the fleet record, the NED frame.

Frames: entities are in ``ned`` (x north, y east, z down, as everywhere in drca-gcs); ``/tf``
places ``ned`` in Foxglove's z-up ``world`` (x east, y north, z up) by a 180 degree turn about
the (1, 1, 0) axis, so the 3-D panel shows north up the screen with ``world`` as display frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

_HALF = math.sqrt(0.5)
#: Colours by DRCA mode (RGBA 0..1); grey when the vehicle is not airborne.
MODE_COLORS = {"free": (0.2, 0.75, 0.3, 1.0), "maintain": (0.95, 0.65, 0.1, 1.0),
               "maneuver": (0.9, 0.15, 0.15, 1.0)}
GROUND_COLOR = (0.5, 0.5, 0.5, 1.0)
VEHICLE_DIAMETER_M = 0.3
DISC_HEIGHT_M = 0.02


def _color(rgba: tuple[float, float, float, float], alpha: float | None = None
           ) -> dict[str, float]:
    r, g, b, a = rgba
    return {"r": r, "g": g, "b": b, "a": a if alpha is None else alpha}


def _pose(x: float, y: float, z: float, yaw_rad: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw_rad / 2),
                            "w": math.cos(yaw_rad / 2)}}


def world_to_ned(stamp: dict[str, int]) -> dict[str, Any]:
    """foxglove.FrameTransform of ``ned`` in ``world`` (ENU, z up)."""
    return {"timestamp": stamp, "parent_frame_id": "world", "child_frame_id": "ned",
            "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
            "rotation": {"x": _HALF, "y": _HALF, "z": 0.0, "w": 0.0}}


def _known(value: Any) -> bool:
    """A finite number (None, NaN and inf are unknown)."""
    return value is not None and math.isfinite(value)


def scene_update(stamp: dict[str, int], sys_id: int, pos_ned_m: list[Any],
                 vel_ned_m_s: list[Any], mode: str | None, present: bool,
                 conflict: bool | None, d_sep_m: float, gamma_m: float) -> dict[str, Any]:
    """foxglove.SceneUpdate of one vehicle: body, velocity arrow (1 s long), d_sep and gamma."""
    if pos_ned_m is None or not all(_known(v) for v in pos_ned_m):
        return {"deletions": [{"timestamp": stamp, "type": 0, "id": f"vehicle {sys_id}"}],
                "entities": []}
    n, e, d = (float(v) for v in pos_ned_m)
    vn, ve = (float(v) if _known(v) else 0.0 for v in (vel_ned_m_s or [0, 0])[:2])
    rgba = MODE_COLORS.get(mode or "", GROUND_COLOR) if present else GROUND_COLOR
    speed = math.hypot(vn, ve)
    entity: dict[str, Any] = {
        "timestamp": stamp, "frame_id": "ned", "id": f"vehicle {sys_id}",
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False,
        "metadata": [{"key": "mode", "value": mode or ""},
                     {"key": "conflict", "value": str(bool(conflict)).lower()},
                     {"key": "present", "value": str(present).lower()}],
        "spheres": [{"pose": _pose(n, e, d), "color": _color(rgba),
                     "size": {"x": VEHICLE_DIAMETER_M, "y": VEHICLE_DIAMETER_M,
                              "z": VEHICLE_DIAMETER_M}}],
        "cylinders": [_disc(n, e, d, 2 * r, rgba, alpha)
                      for r, alpha in ((d_sep_m, 0.35), (gamma_m, 0.08)) if math.isfinite(r)],
        "arrows": [],
        "texts": [{"pose": _pose(n, e, d - 0.4), "billboard": True, "font_size": 14.0,
                   "scale_invariant": True, "color": _color((1.0, 1.0, 1.0, 1.0)),
                   "text": f"{sys_id} {mode or ''}{' conflict' if conflict else ''}"}],
    }
    if speed > 1e-3:
        entity["arrows"].append({
            "pose": _pose(n, e, d, math.atan2(ve, vn)), "shaft_length": speed,
            "shaft_diameter": 0.05, "head_length": 0.15, "head_diameter": 0.12,
            "color": _color(rgba)})
    return {"deletions": [], "entities": [entity]}


def _disc(n: float, e: float, d: float, diameter_m: float,
          rgba: tuple[float, float, float, float], alpha: float) -> dict[str, Any]:
    return {"pose": _pose(n, e, d), "bottom_scale": 1.0, "top_scale": 1.0,
            "size": {"x": diameter_m, "y": diameter_m, "z": DISC_HEIGHT_M},
            "color": _color(rgba, alpha)}


def fleet_record(t_s: float, pos_ned_m: np.ndarray, present: np.ndarray, conflict: np.ndarray,
                 d_sep_m: float) -> dict[str, Any]:
    """drca.Fleet: smallest horizontal distance between airborne vehicles (null if < 2), and
    that minus d_sep (below zero: a collision)."""
    ne = pos_ned_m[present, :2]
    min_sep: float | None = None
    if len(ne) >= 2:
        diff = ne[:, None, :] - ne[None, :, :]
        dist = np.hypot(diff[..., 0], diff[..., 1])
        dist[np.diag_indices(len(ne))] = np.inf
        smallest = float(np.nanmin(dist))
        min_sep = round(smallest, 6) if math.isfinite(smallest) else None
    margin = None if min_sep is None or not math.isfinite(d_sep_m) else round(min_sep - d_sep_m, 6)
    return {"t_s": t_s, "min_separation_m": min_sep, "min_margin_m": margin,
            "d_sep_m": d_sep_m if math.isfinite(d_sep_m) else None,
            "present": int(present.sum()), "in_conflict": int((conflict & present).sum())}
