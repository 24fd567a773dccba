"""Strict JSON: NaN and infinities become null (``NaN`` is not JSON; jq, Loki and browsers refuse
it). ``dumps`` (orjson: a well-kept C encoder, several times faster than the standard library's,
which matters in the 50 Hz flight log and telemetry of 100 vehicles) for the flight log, the
Zenoh telemetry and replies; ``finite`` for the JSON log lines."""

from __future__ import annotations

import math
from typing import Any

import orjson

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def _default(value: Any) -> Any:
    """What orjson does not encode itself: sets (sorted), anything with ``tolist``."""
    if isinstance(value, set | frozenset):
        return sorted(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def dumps(obj: Any) -> bytes:
    """Compact JSON of ``obj`` as UTF-8: NaN and inf as null at any depth; numpy arrays and
    scalars as numbers, tuples as arrays, sets as sorted arrays, non-string keys as strings."""
    return orjson.dumps(obj, default=_default, option=_OPTIONS)


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float, at any depth of dicts, lists and tuples, as None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj
