"""The process's log handler: text lines, or JSON lines for a service manager (docs/service.md).

``--log-format json`` writes one JSON object a line on stderr with ``time`` (ISO 8601, UTC),
``level``, ``logger``, ``message`` and every ``extra=`` field of the record (``exc_info`` as a
traceback string), so journald, Docker or Loki can filter on them. The formatter is
python-json-logger's (it handles extras, exceptions, renames); we add only strict JSON (NaN and
infinities become null, numpy values become numbers and lists).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import sys
from typing import Any

from pythonjsonlogger.json import JsonFormatter

from gcs.json_strict import finite

LOG_FORMATS = ("text", "json")
TEXT_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"
#: Record attributes renamed in a JSON line; the rest of the standard ones are left out.
JSON_RENAMES = {"asctime": "time", "levelname": "level", "name": "logger"}


def _utc_iso(record: logging.LogRecord) -> str:
    return dt.datetime.fromtimestamp(record.created, dt.UTC).isoformat(timespec="milliseconds")


class _Json(JsonFormatter):
    def formatTime(self, record: logging.LogRecord, datefmt: str | None = None) -> str:
        return _utc_iso(record)


def _default(value: Any) -> Any:
    """Extras JSON has no type for: numpy arrays and scalars as lists and numbers, else str."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, set | frozenset):
        return sorted(value, key=str)
    return str(value)



def _dumps(obj: Any, **kw: Any) -> str:
    """Strict JSON: NaN and infinities become null (``NaN`` is not JSON; jq and Loki refuse it)."""
    kw.pop("cls", None)
    try:
        return json.dumps(obj, allow_nan=False, **kw)
    except ValueError:
        return json.dumps(finite(json.loads(json.dumps(obj, **kw))), allow_nan=False, **kw)


def json_formatter() -> logging.Formatter:
    """One JSON object a line: time, level, logger, message, then the record's extras."""
    return _Json("{asctime}{levelname}{name}{message}", style="{",
                 rename_fields=JSON_RENAMES, json_ensure_ascii=False,
                 json_default=_default, json_serializer=_dumps)


def level_for(verbose: int) -> int:
    """``-v`` INFO, ``-vv`` DEBUG, default WARNING."""
    return logging.DEBUG if verbose >= 2 else logging.INFO if verbose == 1 else logging.WARNING


def setup_logging(verbose: int, log_format: str = "text", stream: Any = None) -> None:
    """Replace the root handler: ``log_format`` ``text`` or ``json``, level from ``verbose``."""
    if log_format not in LOG_FORMATS:
        raise ValueError(f"log_format: must be one of {', '.join(LOG_FORMATS)}, "
                         f"got {log_format!r}")
    handler = logging.StreamHandler(sys.stderr if stream is None else stream)
    handler.setFormatter(json_formatter() if log_format == "json"
                         else logging.Formatter(TEXT_FORMAT))
    logging.basicConfig(level=level_for(verbose), handlers=[handler], force=True)
