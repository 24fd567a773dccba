"""Requests to the fleet service's cmd/* queryables are hostile until checked: each bad one is
refused with one line naming the field and the rule (gcs/service/commands.py)."""

from __future__ import annotations

import json

import pytest

from gcs.service.commands import MAX_REQUEST_BYTES, check_request
from gcs.service.service import Refused

MISSION = "vehicle 1, start => (0, 0);\ntakeoff 1, alt => 1;\nland 1;\n"


def _req(obj) -> bytes:
    return json.dumps(obj).encode()


@pytest.mark.parametrize(("command", "payload", "match"), [
    ("reboot", _req({}), r"^command: 'reboot' is not one of"),
    ("hold", b"\xff\xfe", r"^request: not UTF-8 JSON"),
    ("hold", b"{", r"^request: not UTF-8 JSON"),
    ("hold", b"[" * 100_000, r"^request: not UTF-8 JSON"),
    ("hold", b" " * (MAX_REQUEST_BYTES + 1), r"^request: \d+ bytes, more than"),
    ("hold", _req([1, 2]), r"^request: must be a JSON object, got list"),
    ("hold", _req({"vehicles": [1], "all": True}), r"^request: unknown key\(s\) \['all'\]"),
    ("hold", _req({}), r"^vehicles: required$"),
    ("land", _req({"vehicles": "1"}), r"^vehicles: must be a list, got str"),
    ("land", _req({"vehicles": [True]}), r"^vehicles: each must be an integer 1\.\.255"),
    ("estop", _req({"vehicles": [0]}), r"^vehicles: each must be an integer 1\.\.255, got 0"),
    ("estop", _req({"vehicles": [1.0]}), r"^vehicles: each must be an integer"),
    ("abort", _req({"run": ""}), r"^run: must be 1\.\.200 characters"),
    ("abort", _req({"run": 3}), r"^run: must be a str, got int"),
    ("fly", _req({"mission": MISSION}), r"^path: required"),
    ("fly", _req({"mission": MISSION, "path": "../x/**.mission"}), r"^path: .*a file name"),
    ("fly", _req({"mission": MISSION, "path": "m.txt"}), r"^path: .*NAME\.mission"),
    ("fly", _req({"mission": "takeoff 9;", "path": "m.mission"}), r"^mission: m\.mission:1:"),
])
def test_a_bad_request_is_refused_in_one_line_naming_the_field(command, payload, match):
    with pytest.raises(Refused, match=match) as info:
        check_request(command, payload)
    assert "\n" not in str(info.value)


def test_good_requests_come_back_checked():
    assert check_request("hold", _req({"vehicles": [3, 1, 3]}))["vehicles"] == [1, 3]
    assert check_request("land", _req({"vehicles": []}))["vehicles"] == []
    fly = check_request("fly", _req({"mission": MISSION, "path": "dir/hop.mission"}))
    assert fly["parsed"].name == "hop" and tuple(fly["parsed"].sys_ids) == (1,)
