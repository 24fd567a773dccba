"""The links' hot telemetry in one table: what a handler writes, the loop reads as arrays."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mav

from gcs.io.mavlink.link import Telemetry, VehicleLink
from gcs.io.mavlink.telemetry_table import NO_LANDED_STATE, TelemetryTable
from gcs.settings import VehicleSettings


def test_bind_keeps_each_telemetrys_values_and_later_writes_land_in_the_table():
    a = Telemetry(heartbeat_t_s=2.0, custom_mode=7)
    a.pos_ned_m, a.landed_state = np.array([1.0, 2.0, -3.0]), mav.MAV_LANDED_STATE_IN_AIR
    b = Telemetry()
    table = TelemetryTable.bind([a, b])
    assert table.pos_ned_m[0].tolist() == [1.0, 2.0, -3.0] and np.isnan(table.pos_ned_m[1]).all()
    assert table.heartbeat_t_s.tolist() == [2.0, -math.inf]
    assert table.landed_state.tolist() == [mav.MAV_LANDED_STATE_IN_AIR, NO_LANDED_STATE]
    assert (a.custom_mode, b.landed_state) == (7, None)
    b.vel_ned_m_s, b.statustext_count = (0.5, 0.0, -0.1), 3
    assert table.vel_ned_m_s[1].tolist() == [0.5, 0.0, -0.1] and table.statustext_count[1] == 3


def test_a_position_read_is_a_copy_the_next_sample_does_not_change():
    t = Telemetry()
    t.pos_ned_m = (1.0, 0.0, 0.0)
    held = t.pos_ned_m
    t.pos_ned_m = (9.0, 9.0, 9.0)
    assert held.tolist() == [1.0, 0.0, 0.0] and t.pos_ned_m.tolist() == [9.0, 9.0, 9.0]


def test_a_links_handlers_write_its_row_of_the_loops_table():
    link = VehicleLink(VehicleSettings(3, "udpout:127.0.0.1:9"), None,  # type: ignore[arg-type]
                       now_s=lambda: 5.0)
    table = TelemetryTable.bind([Telemetry(), link.telemetry])
    autopilot = mav.MAVLink(None, srcSystem=3, srcComponent=mav.MAV_COMP_ID_AUTOPILOT1)
    for msg in (mav.MAVLink_local_position_ned_message(0, 1, 2, -1, 0.1, 0.2, 0.3),
                mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                              mav.MAV_MODE_FLAG_SAFETY_ARMED, 6 << 16,
                                              mav.MAV_STATE_ACTIVE, 3)):
        link._on_message(autopilot.decode(bytearray(msg.pack(autopilot))))
    assert table.position_t_s[1] == table.heartbeat_t_s[1] == 5.0
    np.testing.assert_allclose(table.pos_ned_m[1], [1, 2, -1])
    np.testing.assert_allclose(table.vel_ned_m_s[1], [0.1, 0.2, 0.3], rtol=1e-6)
    assert table.custom_mode[1] == 6 << 16 and link.telemetry.armed and link.link_up()
    assert table.heartbeat_t_s[0] == -math.inf              # the other row is untouched


def test_each_heartbeat_that_flips_the_armed_flag_counts_once():
    link = VehicleLink(VehicleSettings(3, "udpout:127.0.0.1:9"), None,  # type: ignore[arg-type]
                       now_s=lambda: 5.0)
    table = TelemetryTable.bind([link.telemetry])
    autopilot = mav.MAVLink(None, srcSystem=3, srcComponent=mav.MAV_COMP_ID_AUTOPILOT1)
    armed = mav.MAV_MODE_FLAG_SAFETY_ARMED
    for base_mode in (0, armed, armed, 0, armed):
        msg = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                            base_mode, 0, mav.MAV_STATE_ACTIVE, 3)
        link._on_message(autopilot.decode(bytearray(msg.pack(autopilot))))
    assert table.arming_changes[0] == link.telemetry.arming_changes == 3
