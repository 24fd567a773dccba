"""A schema check for TOML tables, driven by dataclass field annotations (docs/config.md).

:func:`build` turns one TOML table into the keyword arguments of a dataclass: every key must be a
field, every required field must be given, and every value must match its field's annotation
(``bool`` is not an ``int``, ``1.0`` is not an ``int``, a float is finite, a ``tuple[...]`` is an
array, a ``dict[str, X]`` is a table, a ``Path`` is a string resolved against a base directory,
a dataclass is a sub-table).
A :class:`Range` from the caller's table bounds numbers. Every error is a ConfigError whose
message starts with the full key (``vehicle[2].mocap_id: must be 1..65535, got 70000``).

Adding a field to a settings dataclass is enough to have it checked; a range is one more entry.
"""

from __future__ import annotations

import dataclasses
import math
import os
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.errors import ConfigError

__all__ = ["Range", "build", "show", "table"]


@dataclass(frozen=True, slots=True)
class Range:
    """Bounds of a number (and of every number inside an array or table value)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    """True: the value must be > lo (e.g. a rate or a timeout); False: >= lo."""

    def check(self, value: float, key: str) -> None:
        low_ok = self.lo is None or (value > self.lo if self.lo_open else value >= self.lo)
        if low_ok and (self.hi is None or value <= self.hi):
            return
        if self.lo is not None and self.hi is not None and not self.lo_open:
            rule = f"{_num(self.lo)}..{_num(self.hi)}"
        else:
            parts = [] if self.lo is None else [f"{'>' if self.lo_open else '>='} {_num(self.lo)}"]
            parts += [] if self.hi is None else [f"<= {_num(self.hi)}"]
            rule = " and ".join(parts)
        raise ConfigError(f"{key}: must be {rule}, got {_num(value)}")


def _num(value: float) -> str:
    return show(value) if isinstance(value, int) else f"{value:g}"


def show(value: object) -> str:
    """A TOML value as an error message shows it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int) and abs(value) >= 10**20:
        return f"a {len(str(abs(value)))}-digit integer"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:40] + "..."
        return repr(text)
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return str(value)


def table(value: object, key: str) -> dict[str, Any]:
    """``value`` as a TOML table, or a ConfigError naming ``key``."""
    if not isinstance(value, dict):
        raise ConfigError(f"{key}: must be a table, got {show(value)}")
    return value


def build(cls: type, data: object, prefix: str, *, ranges: Mapping[str, Range],
          rule_prefix: str, base_dir: Path, skip: frozenset[str] = frozenset()) -> dict[str, Any]:
    """Check ``data`` (a TOML table) against dataclass ``cls``; return its keyword arguments.

    ``prefix`` names the table in messages (``vehicle[2]``); ``rule_prefix`` looks up ``ranges``
    (``vehicle``: ``ranges["vehicle.mocap_id"]``). Fields in ``skip`` are not TOML keys here.
    """
    values = table(data, prefix)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in skip}
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in fields:
            raise ConfigError(f"{prefix}.{key}: unknown key (known: {', '.join(sorted(fields))})")
        out[key] = convert(value, hints[key], f"{prefix}.{key}",
                           ranges.get(f"{rule_prefix}.{key}"), base_dir)
    for name, f in fields.items():
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and name not in out:
            raise ConfigError(f"{prefix}.{name}: required")
    return out


def convert(value: object, tp: Any, key: str, rule: Range | None, base_dir: Path) -> Any:
    """``value`` checked against annotation ``tp`` (and ``rule``), converted to its Python type."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        options = [a for a in args if a is not type(None)]
        if len(options) != 1:
            raise TypeError(f"{key}: unsupported annotation {tp}")
        return convert(value, options[0], key, rule, base_dir)
    if origin is tuple:
        if not isinstance(value, list):
            raise ConfigError(f"{key}: must be an array, got {show(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            item_types = [args[0]] * len(value)
        elif len(value) != len(args):
            raise ConfigError(f"{key}: must be an array of {len(args)}, got {len(value)} items")
        else:
            item_types = list(args)
        return tuple(convert(v, t, f"{key}[{i + 1}]", rule, base_dir)
                     for i, (v, t) in enumerate(zip(value, item_types, strict=True)))
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):   # a sub-table ([zenoh.auth])
        return tp(**build(tp, value, key, ranges={}, rule_prefix=key, base_dir=base_dir))
    if origin is dict:
        return {k: convert(v, args[1], f"{key}.{k}", rule, base_dir)
                for k, v in table(value, key).items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {show(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: must be an integer, got {show(value)}")
        if rule is not None:
            rule.check(value, key)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: must be a number, got {show(value)}")
        try:
            number = float(value)
        except OverflowError:       # a TOML integer beyond the float range
            number = math.inf if value > 0 else -math.inf
        if not math.isfinite(number):
            raise ConfigError(f"{key}: must be a finite number, got {show(number)}")
        if rule is not None:
            rule.check(number, key)
        return number
    if tp is str or tp is Path:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: must be a string, got {show(value)}")
        if tp is str:
            return value
        if not value or "\0" in value:
            raise ConfigError(f"{key}: must be a path, got {show(value)}")
        return Path(os.path.normpath(base_dir / value))
    raise TypeError(f"{key}: unsupported annotation {tp}")
