"""JSON Schemas of the flight log's channels (docs/flight_log.md).

The ``foxglove.*`` schemas describe the subset of Foxglove's well-known message types that the log
writes (same names and field layout, so Foxglove's 3-D, Log and Plot panels read them natively);
the ``drca.*`` schemas describe our own records field by field.
"""

from __future__ import annotations

import json
from typing import Any

NUM = {"type": "number"}
NUM_OR_NULL = {"type": ["number", "null"]}
BOOL = {"type": "boolean"}
STR = {"type": "string"}


def _obj(title: str | None = None, **props: Any) -> dict[str, Any]:
    schema: dict[str, Any] = {"type": "object", "properties": props}
    if title:
        schema["title"] = title
    return schema


def _vec(n: int, item: dict[str, Any] = NUM_OR_NULL) -> dict[str, Any]:
    return {"type": "array", "items": item, "minItems": n, "maxItems": n}


TIME = _obj("time", sec={"type": "integer", "minimum": 0},
            nsec={"type": "integer", "minimum": 0, "maximum": 999_999_999})
VECTOR3 = _obj("foxglove.Vector3", x=NUM, y=NUM, z=NUM)
QUATERNION = _obj("foxglove.Quaternion", x=NUM, y=NUM, z=NUM, w=NUM)
COLOR = _obj("foxglove.Color", r=NUM, g=NUM, b=NUM, a=NUM)
POSE = _obj("foxglove.Pose", position=VECTOR3, orientation=QUATERNION)
KEY_VALUE = _obj("foxglove.KeyValuePair", key=STR, value=STR)

ARROW = _obj("foxglove.ArrowPrimitive", pose=POSE, shaft_length=NUM, shaft_diameter=NUM,
             head_length=NUM, head_diameter=NUM, color=COLOR)
SPHERE = _obj("foxglove.SpherePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
CYLINDER = _obj("foxglove.CylinderPrimitive", pose=POSE, size=VECTOR3, bottom_scale=NUM,
                top_scale=NUM, color=COLOR)
TEXT = _obj("foxglove.TextPrimitive", pose=POSE, billboard=BOOL, font_size=NUM,
            scale_invariant=BOOL, color=COLOR, text=STR)
ENTITY = _obj("foxglove.SceneEntity", timestamp=TIME, frame_id=STR, id=STR,
              lifetime=_obj("duration", sec={"type": "integer"}, nsec={"type": "integer"}),
              frame_locked=BOOL, metadata={"type": "array", "items": KEY_VALUE},
              arrows={"type": "array", "items": ARROW},
              spheres={"type": "array", "items": SPHERE},
              cylinders={"type": "array", "items": CYLINDER},
              texts={"type": "array", "items": TEXT})

SCENE_UPDATE = _obj("foxglove.SceneUpdate",
                    deletions={"type": "array", "items": _obj(
                        "foxglove.SceneEntityDeletion", timestamp=TIME,
                        type={"type": "integer", "enum": [0, 1]}, id=STR)},
                    entities={"type": "array", "items": ENTITY})
POSES_IN_FRAME = _obj("foxglove.PosesInFrame", timestamp=TIME, frame_id=STR,
                      poses={"type": "array", "items": POSE})
FRAME_TRANSFORM = _obj("foxglove.FrameTransform", timestamp=TIME, parent_frame_id=STR,
                       child_frame_id=STR, translation=VECTOR3, rotation=QUATERNION)
LOG = _obj("foxglove.Log", timestamp=TIME,
           level={"type": "integer", "enum": [0, 1, 2, 3, 4, 5],
                  "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
           message=STR, name=STR, file=STR, line={"type": "integer", "minimum": 0},
           t_s={**NUM, "description": "loop time of the event [s]"},
           kind={**STR, "description": "event kind (docs/flight_log.md)"},
           fields={"type": "object", "description": "the event's own fields"})

META = {**_obj("drca.Meta", kind=STR, mission=_obj(name=STR, path=STR,
                                                   text={"type": ["string", "null"]}),
               vehicles=_obj(sys_id={"type": "array", "items": {"type": "integer"}},
                             drca={"type": "array", "items": BOOL}),
               params={"type": "object"}, algorithms={"type": "array", "items": STR},
               command_path=STR, rate_hz=NUM, wall_time_unix_s=NUM,
               start_unix_ns={"type": "integer"}),
        "required": ["kind", "vehicles", "params", "start_unix_ns"]}


def vehicle_state_schema(vectors: dict[str, int], flags: tuple[str, ...],
                         labels: tuple[str, ...]) -> dict[str, Any]:
    """``drca.VehicleState``: one vehicle's row of one control tick."""
    props: dict[str, Any] = {
        "t_s": {**NUM, "description": "loop time [s] (log_time is Unix ns)"},
        "sys_id": {"type": "integer"},
        "age_s": {**NUM_OR_NULL, "description": "age of the state (daemon) [s]"},
        "speed_ne_m_s": {**NUM_OR_NULL, "description": "horizontal speed [m/s]"},
    }
    props.update({name: _vec(n) for name, n in vectors.items()})
    props.update({name: {"type": ["boolean", "null"]} for name in flags})
    props.update({name: {"type": ["string", "null"]} for name in labels})
    return {**_obj("drca.VehicleState", **props), "required": ["t_s", "sys_id"]}


FLEET = {**_obj("drca.Fleet", t_s=NUM, min_separation_m=NUM_OR_NULL, min_margin_m=NUM_OR_NULL,
                d_sep_m=NUM_OR_NULL,
                present={"type": "integer"}, in_conflict={"type": "integer"}),
         "required": ["t_s"]}


def encode(schema: dict[str, Any]) -> bytes:
    return json.dumps({"$schema": "https://json-schema.org/draft/2020-12/schema", **schema},
                      separators=(",", ":")).encode()
