"""``--log-format json`` and ``-v``: what a service manager gets on stderr (docs/service.md)."""

from __future__ import annotations

import io
import json
import logging

import pytest
from pymavlink.dialects.v20 import common as mav

from gcs.cli import build_parser, main
from gcs.io.mavlink.link import VehicleLink
from gcs.logging_setup import setup_logging
from gcs.settings import VehicleSettings


@pytest.fixture
def restore_root_logging():
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    yield
    root.handlers[:], root.level = handlers, level


def _lines(stream: io.StringIO) -> list[dict]:
    return [json.loads(line) for line in stream.getvalue().splitlines()]


def test_json_lines_carry_time_level_logger_message_and_extras(restore_root_logging):
    out = io.StringIO()
    setup_logging(1, "json", stream=out)
    logging.getLogger("gcs.app").info("vehicle %d: connected", 3, extra={"vehicle": 3})
    logging.getLogger("gcs.app").debug("not at -v")
    try:
        raise RuntimeError("boom")
    except RuntimeError:
        logging.getLogger("gcs.daemon").exception("tick failed")
    first, second = _lines(out)
    assert set(first) == {"time", "level", "logger", "message", "vehicle"}
    assert first["level"] == "INFO" and first["logger"] == "gcs.app"
    assert first["message"] == "vehicle 3: connected" and first["vehicle"] == 3
    assert first["time"].endswith("+00:00")                          # ISO 8601, UTC
    assert second["level"] == "ERROR" and "RuntimeError: boom" in second["exc_info"]


def test_json_lines_are_strict_json_for_numpy_and_nan_extras(restore_root_logging):
    import numpy as np

    out = io.StringIO()
    setup_logging(1, "json", stream=out)
    logging.getLogger("gcs.daemon").info("sep", extra={"pos_ned_m": np.array([1.0, np.nan]),
                                                       "min_sep_m": float("inf"),
                                                       "speed_m_s": np.float64(0.5)})
    line = out.getvalue().strip()
    record = json.loads(line, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    assert record["pos_ned_m"] == [1.0, None] and record["min_sep_m"] is None
    assert record["speed_m_s"] == 0.5


def test_text_is_the_default_and_levels_follow_v(restore_root_logging):
    out = io.StringIO()
    setup_logging(0, stream=out)
    logging.getLogger("gcs.x").info("hidden")
    logging.getLogger("gcs.x").warning("shown")
    assert out.getvalue().rstrip().endswith("WARNING gcs.x: shown")
    assert "hidden" not in out.getvalue()
    with pytest.raises(ValueError, match="log_format: must be one of text, json, got 'xml'"):
        setup_logging(0, "xml")


@pytest.mark.parametrize("argv", [
    ["--log-format", "json", "run", "--config", "c.toml"],
    ["run", "--config", "c.toml", "--log-format", "json"],
])
def test_log_format_is_global_before_or_after_the_command(argv):
    args = build_parser().parse_args(argv)
    assert args.log_format == "json"
    assert build_parser().parse_args(["check", "m.mission"]).log_format == "text"


def test_a_user_error_stays_one_plain_line_under_json(restore_root_logging, capsys, tmp_path):
    missing = tmp_path / "nope.mission"
    assert main(["check", str(missing), "--log-format", "json", "-v"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("drca-gcs: error:")       # a user error stays one plain line
    assert logging.getLogger().level == logging.INFO


class _Transport:
    def attach(self, *args, **kw):
        return None


def _heartbeat(base_mode: int) -> mav.MAVLink_message:
    sender = mav.MAVLink(None, srcSystem=4, srcComponent=mav.MAV_COMP_ID_AUTOPILOT1)
    msg = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                        base_mode, 0, mav.MAV_STATE_STANDBY, 3)
    return mav.MAVLink(None).decode(bytearray(msg.pack(sender)))


def test_v_shows_connect_arming_and_link_back(restore_root_logging, caplog):
    clock = [100.0]
    link = VehicleLink(VehicleSettings(system_id=4, endpoint="udpin:127.0.0.1:14550"),
                       _Transport(), now_s=lambda: clock[0], link_timeout_s=3.0)  # type: ignore[arg-type]
    caplog.set_level(logging.INFO, logger="gcs.io.mavlink.link")
    link._on_message(_heartbeat(0))
    link._on_message(_heartbeat(0))                         # nothing new: no line
    link._on_message(_heartbeat(mav.MAV_MODE_FLAG_SAFETY_ARMED))
    clock[0] += 5.0
    link._on_message(_heartbeat(mav.MAV_MODE_FLAG_SAFETY_ARMED))
    messages = [r.getMessage() for r in caplog.records]
    assert messages == ["vehicle 4: connected on udpin:127.0.0.1:14550 (MAV_AUTOPILOT_PX4)",
                        "vehicle 4: armed",
                        "vehicle 4: link back after 5.0 s without heartbeat"]
    assert caplog.records[0].vehicle == 4 and caplog.records[1].armed is True
