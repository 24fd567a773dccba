"""Errors raised by drca-gcs.

Every error the ground station raises on purpose derives from :class:`GcsError`, so the CLI can
print it as one line and exit non-zero. Families also subclass a builtin, so callers may catch
either (``except ValueError`` still catches a bad mission file)::

    GcsError(Exception)
    ├── ConfigError(GcsError, ValueError)          bad settings or DRCA parameters
    ├── MissionParseError(GcsError, ValueError)    bad mission script, found before anything flies
    ├── MissionRuntimeError(GcsError)              mission failed while flying (e.g. arrive timeout)
    ├── LinkError(GcsError)                        MAVLink transport failed
    │   └── LinkTimeout(LinkError, TimeoutError)   no answer within the deadline
    ├── CommandRejected(GcsError)                  vehicle answered MAV_RESULT other than ACCEPTED
    └── LogFormatError(GcsError, ValueError)       file is not a readable flight log

Errors carry structured fields, and their message is built from those fields. Lower-layer
exceptions are translated at the adapter with ``raise ... from exc``.
"""

from __future__ import annotations

__all__ = [
    "CommandRejected",
    "ConfigError",
    "GcsError",
    "LinkError",
    "LinkTimeout",
    "LogFormatError",
    "MissionParseError",
    "MissionRuntimeError",
]


class GcsError(Exception):
    """Root of every error drca-gcs raises on purpose."""


class ConfigError(GcsError, ValueError):
    """Invalid settings or parameters (names the setting and the rule broken)."""


class _SourceLocatedError(GcsError):
    """An error at a place in a mission file; ``str()`` is ``path:line:col: message``.

    ``line`` and ``col`` are 1-based; 0 means "no position" (e.g. the file could not be read).
    """

    def __init__(self, path: str, line: int, col: int, message: str) -> None:
        self.path = str(path)
        self.line = int(line)
        self.col = int(col)
        self.message = message
        super().__init__(f"{self.path}:{self.line}:{self.col}: {message}")

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.path, self.line, self.col, self.message))


class MissionParseError(_SourceLocatedError, ValueError):
    """A mission script is invalid: a syntax error or a static check failed at load time."""


class MissionRuntimeError(_SourceLocatedError):
    """A mission failed while executing (e.g. an ``arrive`` timed out); points at the command."""


class LinkError(GcsError):
    """The MAVLink link failed (socket error, lost vehicle, malformed traffic)."""


class LinkTimeout(LinkError, TimeoutError):
    """No answer arrived before the deadline."""


class CommandRejected(GcsError):
    """A vehicle answered a command with a MAV_RESULT other than ACCEPTED.

    Fields: ``vehicle`` (MAVLink system id), ``command`` (e.g. ``"MAV_CMD_COMPONENT_ARM_DISARM"``),
    ``result`` (the MAV_RESULT name, e.g. ``"MAV_RESULT_DENIED"``), ``reason`` (what the
    autopilot said about it in STATUSTEXT, e.g. ``"Arm: AHRS: waiting for home"``, or "").
    """

    def __init__(self, vehicle: int, command: str, result: str, reason: str = "") -> None:
        self.vehicle = int(vehicle)
        self.command = command
        self.result = result
        self.reason = reason
        said = f' (autopilot: "{reason}")' if reason else ""
        super().__init__(f"vehicle {self.vehicle}: {command} rejected with {result}{said}")

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.vehicle, self.command, self.result, self.reason))


class LogFormatError(GcsError, ValueError):
    """A file is not a readable drca-gcs flight log (the message names the file)."""
