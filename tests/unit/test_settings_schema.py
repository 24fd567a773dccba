"""gcs.schema: the generic check a settings dataclass gets from its field annotations."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from gcs.errors import ConfigError
from gcs.schema import Range, build


@dataclass(frozen=True)
class _Fleet:  # a table another engineer might add: no checking code of its own
    origin: tuple[float, float]
    start_tolerance_m: float = 0.5
    count: int = 1
    enabled: bool = False
    name: str = "lab"
    log: Path | None = None
    ids: tuple[int, ...] = ()
    names: dict[str, int] = field(default_factory=dict)


RANGES = {"fleet.start_tolerance_m": Range(0, 10, lo_open=True), "fleet.ids": Range(1, 254),
          "fleet.names": Range(1, 9)}


def _build(table: dict) -> dict:
    return build(_Fleet, table, "fleet", rule_prefix="fleet", ranges=RANGES,
                 base_dir=Path("/etc/drca"))


def test_values_are_converted_and_paths_resolve_against_the_base_directory():
    out = _build({"origin": [1, 2.5], "count": 3, "enabled": True, "log": "logs/x",
                  "ids": [1, 2], "names": {"cf1": 1}})
    assert out == {"origin": (1.0, 2.5), "count": 3, "enabled": True,
                   "log": Path("/etc/drca/logs/x"), "ids": (1, 2), "names": {"cf1": 1}}
    assert isinstance(out["origin"][0], float)
    assert _build({"origin": [0, 0], "log": "/abs/y"})["log"] == Path("/abs/y")


@pytest.mark.parametrize(("table", "message"), [
    ({}, "fleet.origin: required"),
    ({"origin": [0, 0], "extra": 1}, "fleet.extra: unknown key (known: count, enabled, ids, log, "
                                     "name, names, origin, start_tolerance_m)"),
    ({"origin": [0]}, "fleet.origin: must be an array of 2, got 1 items"),
    ({"origin": "0,0"}, "fleet.origin: must be an array, got '0,0'"),
    ({"origin": [0, float("nan")]}, "fleet.origin[2]: must be a finite number, got nan"),
    ({"origin": [0, True]}, "fleet.origin[2]: must be a number, got true"),
    ({"origin": [0, 0], "count": True}, "fleet.count: must be an integer, got true"),
    ({"origin": [0, 0], "count": 1.0}, "fleet.count: must be an integer, got 1.0"),
    ({"origin": [0, 0], "enabled": 1}, "fleet.enabled: must be true or false, got 1"),
    ({"origin": [0, 0], "name": 5}, "fleet.name: must be a string, got 5"),
    ({"origin": [0, 0], "log": ""}, "fleet.log: must be a path, got ''"),
    ({"origin": [0, 0], "start_tolerance_m": 0}, "fleet.start_tolerance_m: must be > 0 and "
                                                 "<= 10, got 0"),
    ({"origin": [0, 0], "start_tolerance_m": float("inf")},
     "fleet.start_tolerance_m: must be a finite number, got inf"),
    ({"origin": [0, 0], "ids": [1, 255]}, "fleet.ids[2]: must be 1..254, got 255"),
    ({"origin": [0, 0], "names": {"a": 10}}, "fleet.names.a: must be 1..9, got 10"),
    ({"origin": [0, 0], "names": [1]}, "fleet.names: must be a table, got an array"),
    ("x", "fleet: must be a table, got 'x'"),
])
def test_every_rule_names_the_full_key(table, message):
    with pytest.raises(ConfigError) as info:
        _build(table)
    assert str(info.value) == message
