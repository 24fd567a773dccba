"""MAVLink transports over real loopback sockets and a pty: spellings, stream parsing, routing,
peer lock, targeted replies, reconnect, and the per-frame .tlog."""

from __future__ import annotations

import asyncio
import itertools
import os
import socket
import struct
import time
import tty

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec
from gcs.errors import ConfigError
from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mavlink.transport import LinkStats, Transports, is_loopback, unsigned_warning
from gcs.io.ports import free_udp_port
from gcs.settings import VehicleSettings, parse_endpoint


@pytest.mark.parametrize(("text", "parts"), [
    ("udpin:0.0.0.0:14550", ("udpin", "0.0.0.0", 14550)),
    ("udpout:127.0.0.1:18570", ("udpout", "127.0.0.1", 18570)),
    ("tcp:127.0.0.1:5760", ("tcp", "127.0.0.1", 5760)),
    ("tcpin:0.0.0.0:5760", ("tcpin", "0.0.0.0", 5760)),
    ("serial:/dev/ttyUSB0:57600", ("serial", "/dev/ttyUSB0", 57600)),
    ("/dev/ttyUSB0:57600", ("serial", "/dev/ttyUSB0", 57600)),
    ("/dev/serial/by-id/usb-3DR_Radio-if00,115200",
     ("serial", "/dev/serial/by-id/usb-3DR_Radio-if00", 115200)),
])
def test_every_mavutil_spelling_parses(text, parts):
    assert parse_endpoint(text, "x") == parts


@pytest.mark.parametrize("text", ["udp:h:1", "tcp:h:0", "tcp:h:65536", "tcpin::5760",
                                  "serial:ttyUSB0:57600", "/dev/ttyUSB0", "/dev/ttyUSB0:fast",
                                  "tcp:h:１２", "/dev/ttyUSB0:10", 14550])
def test_bad_spellings_are_one_line_errors_naming_the_key(text):
    with pytest.raises(ConfigError, match=r"^vehicle 3 endpoint: expected one of udpin:HOST"):
        parse_endpoint(text, "vehicle 3 endpoint")


def test_peer_only_for_udpin_and_numeric():
    assert VehicleSettings(1, "udpin:0.0.0.0:14550", peer="10.0.0.7:14555").peer
    with pytest.raises(ConfigError, match=r"vehicle\.peer: only for a udpin endpoint"):
        VehicleSettings(1, "tcp:127.0.0.1:5760", peer="10.0.0.7:14555")
    with pytest.raises(ConfigError, match=r"vehicle\.peer: expected a numeric IP HOST:PORT"):
        VehicleSettings(1, "udpin:0.0.0.0:14550", peer="drone.local:14555")


def test_loopback_is_told_from_the_rest():
    assert is_loopback("udpin:127.0.0.1:14550") and is_loopback("tcp:localhost:5760")
    assert is_loopback("udpout:::1:14540")
    assert not is_loopback("udpin:0.0.0.0:14550")
    assert not is_loopback("tcp:192.168.1.20:5760")
    assert not is_loopback("/dev/ttyUSB0:57600")


def test_unsigned_links_off_this_host_get_one_warning_line():
    endpoints = {1: "udpout:127.0.0.1:18570", 2: "udpin:0.0.0.0:14550", 3: "/dev/ttyUSB0:57600"}
    line = unsigned_warning(endpoints, signed=False)
    assert line is not None and "\n" not in line
    assert "vehicle 2 (udpin:0.0.0.0:14550)" in line and "vehicle 3 (/dev/ttyUSB0:57600)" in line
    assert "vehicle 1" not in line and "gcs.signing_key" in line
    assert unsigned_warning(endpoints, signed=True) is None
    assert unsigned_warning({1: "tcp:localhost:5760"}, signed=False) is None


def _frames(sys_id: int, n: int) -> list[mav.MAVLink_message]:
    return [mav.MAVLink_local_position_ned_message(k, k, -k, 0.5, 0.1, 0.2, 0.3)
            if k % 3 else mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)
            for k in range(n)]


@settings(max_examples=60, deadline=None)
@given(cuts=st.lists(st.integers(0, 400), max_size=40), signed=st.booleans())
def test_a_stream_cut_anywhere_decodes_every_frame_once(cuts, signed):
    key = bytes(range(32)) if signed else None
    tx, rx = Codec(1, key, initial_timestamp=1), Codec(255, key, initial_timestamp=0)
    data = tx.encode(_frames(1, 12))
    points = sorted({c % (len(data) + 1) for c in cuts} | {0, len(data)})
    got = []
    for a, b in itertools.pairwise(points):
        got += rx.decode_stream(data[a:b])
    assert [m.get_type() for m in got] == [m.get_type() for m in _frames(1, 12)]
    assert [getattr(m, "time_boot_ms", None) for m in got] == \
        [getattr(m, "time_boot_ms", None) for m in _frames(1, 12)]
    assert rx.stats.bad_frames == 0 and rx.stats.signing_refused == 0


def test_the_datagram_decoder_still_drops_a_truncated_tail():
    tx, rx = Codec(1), Codec(255)
    data = tx.encode(_frames(1, 3))
    assert len(rx.decode(data[:-4])) == 2 and rx.stats.bad_frames == 1
    assert len(rx.decode(data)) == 3          # the next datagram is not eaten


ATT = mav.MAVLink_attitude_message(7, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
HB_AND_POS_IDS = frozenset({mav.MAVLINK_MSG_ID_HEARTBEAT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED})


@settings(max_examples=80, deadline=None)
@given(kinds=st.lists(st.sampled_from(["hb", "pos", "att", "garbage", "bad_crc", "bad_flags"]),
                      min_size=1, max_size=6), cut=st.integers(0, 8))
def test_decoding_only_some_ids_gives_those_messages_as_a_full_decode_does(kinds, cut):
    """Whatever a datagram holds (whole frames, garbage, a cut tail, a frame with a wrong
    checksum or unknown incompat flags), it yields the frames a full decode does, in order, and
    counts the same bad frames; of a datagram of whole frames, those of ids not decoded come
    raw (their bytes and source), counted; any other datagram is decoded in full."""
    tx = Codec(4)
    made = {"hb": HB, "pos": _pos(1.5), "att": ATT}

    def frame(kind: str) -> bytes:
        if kind == "garbage":
            return b"\x55\xaa\x00garbage"
        data = bytearray(tx.encode_one(made.get(kind, HB)))
        if kind == "bad_crc":
            data[-1] ^= 0x5A
        elif kind == "bad_flags":
            data[2] |= 0x04
        return bytes(data)

    data = b"".join(frame(k) for k in kinds)
    data = data[:len(data) - cut] if cut else data
    full, some = Codec(255), Codec(255, decode_ids=HB_AND_POS_IDS)
    everything, got = full.decode(data), some.decode(data)
    wanted = {"HEARTBEAT", "LOCAL_POSITION_NED"}
    assert [m.get_msgbuf() for m in got if m.get_type() in wanted] == \
        [m.get_msgbuf() for m in everything if m.get_type() in wanted]
    assert [m.get_msgbuf() for m in got if m.get_type() not in wanted] == \
        [m.get_msgbuf() for m in everything if m.get_type() not in wanted]
    raw = [m for m in got if m.get_type() == "RAW"]
    assert all(m.get_srcSystem() == 4 and m.get_srcComponent() == 1 for m in raw)
    assert some.stats.raw_frames == len(raw) and some.stats.datagrams == 1
    if "garbage" not in kinds and not cut:          # whole frames: every other id comes raw
        assert len(raw) == kinds.count("att")
        assert some.stats.bad_frames == full.stats.bad_frames \
            == kinds.count("bad_crc") + kinds.count("bad_flags")
    else:                                           # not whole frames: decoded in full
        assert (some.stats.bad_frames, raw) == (full.stats.bad_frames, [])


def test_with_signing_every_frame_is_decoded_and_checked():
    key = bytes(range(32))
    tx = Codec(4, key, initial_timestamp=1)
    rx = Codec(255, key, initial_timestamp=0, decode_ids=HB_AND_POS_IDS)
    got = rx.decode(tx.encode([HB, ATT]))
    assert [m.get_type() for m in got] == ["HEARTBEAT", "ATTITUDE"] and rx.stats.raw_frames == 0
    assert rx.decode(Codec(4).encode([ATT])) == [] and rx.stats.signing_refused == 1


class _Sink:
    def __init__(self) -> None:
        self.messages: list[mav.MAVLink_message] = []
        self.stats = LinkStats()


def _vehicle_bytes(sys_id: int, *messages: mav.MAVLink_message) -> bytes:
    return Codec(sys_id).encode(messages)


HB = mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)


def _pos(x: float) -> mav.MAVLink_message:
    return mav.MAVLink_local_position_ned_message(0, x, 0, 0, 0, 0, 0)


def _ack(result: int, target: tuple[int, int]) -> mav.MAVLink_message:
    return mav.MAVLink_command_ack_message(400, result, 0, 0, *target)


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(1.0)
    return s


async def _settle(t, datagrams: int, timeout_s: float = 5.0) -> None:
    """Until transport ``t`` has decoded ``datagrams`` datagrams in all (a fixed 50 ms pause
    was too short on a loaded machine), then one more turn of the loop for their handlers."""
    async with asyncio.timeout(timeout_s):
        while t.codec_stats.datagrams < datagrams:
            await asyncio.sleep(0.005)
    await asyncio.sleep(0)


@pytest.mark.asyncio
async def test_shared_udpin_routes_by_address_and_system_id_and_locks_peers(tmp_path, caplog):
    port = free_udp_port()
    a, b, spoofer = _udp(), _udp(), _udp()
    gcs = ("127.0.0.1", port)
    async with Transports(255, None, None) as pool:
        t = await pool.get(f"udpin:127.0.0.1:{port}", "x")
        assert await pool.get(f"udpin:127.0.0.1:{port}", "y") is t       # one socket, shared
        sinks = {1: _Sink(), 2: _Sink()}
        routes = {s: t.attach(s, sinks[s].messages.append, sinks[s].stats) for s in (1, 2)}
        a.sendto(_vehicle_bytes(1, _pos(9.0)), gcs)          # before any heartbeat: dropped
        a.sendto(_vehicle_bytes(1, HB, _pos(1.0)), gcs)      # vehicle 1 locks to a
        b.sendto(_vehicle_bytes(2, HB, _pos(2.0)), gcs)      # vehicle 2 to b
        await _settle(t, 3)
        spoofer.sendto(_vehicle_bytes(1, HB, _pos(50.0), _ack(2, (255, 190))), gcs)
        spoofer.sendto(_vehicle_bytes(7, HB), gcs)           # nobody's system id
        a.sendto(_vehicle_bytes(1, _ack(2, (254, 190)), _ack(2, (255, 1)), _ack(0, (255, 190)),
                                _ack(0, (0, 0))), gcs)
        await _settle(t, 6)
        kinds = [(m.get_type(), getattr(m, "x", None)) for m in sinks[1].messages]
        assert kinds == [("HEARTBEAT", None), ("LOCAL_POSITION_NED", 1.0), ("COMMAND_ACK", None),
                         ("COMMAND_ACK", None)]
        assert [m.target_system for m in sinks[1].messages[2:]] == [255, 0]
        assert [m.x for m in sinks[2].messages if m.get_type() == "LOCAL_POSITION_NED"] == [2.0]
        s1 = sinks[1].stats
        assert (s1.before_lock, s1.wrong_peer, s1.not_for_us) == (1, 3, 2)
        assert t.stats.unrouted == 1
        spoofer.sendto(_vehicle_bytes(1, HB), gcs)          # the same spoofer: no second line
        await _settle(t, 7)
        warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
        assert len(warned) == 1 and f"from 127.0.0.1:{spoofer.getsockname()[1]}" in warned[0]
        assert t.peer_text(routes[1]) == f"127.0.0.1:{a.getsockname()[1]}"
        # replies go to the locked peer only
        assert t.send(routes[1], mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0,
                                                                  0, 0))
        msg = Codec(1).decode(a.recv(300))[0]
        assert msg.get_type() == "COMMAND_LONG" and msg.target_system == 1
        spoofer.setblocking(False)
        with pytest.raises(BlockingIOError):
            spoofer.recv(300)
    for s in (a, b, spoofer):
        s.close()


@pytest.mark.asyncio
async def test_a_configured_peer_ignores_an_earlier_heartbeat_from_elsewhere():
    port = free_udp_port()
    real, spoofer = _udp(), _udp()
    gcs = ("127.0.0.1", port)
    async with Transports(255, None, None) as pool:
        t = await pool.get(f"udpin:127.0.0.1:{port}", "x")
        sink = _Sink()
        route = t.attach(1, sink.messages.append, sink.stats, real.getsockname())
        assert t.send(route, HB)                 # a configured peer is known before it speaks
        assert Codec(1).decode(real.recv(300))[0].get_type() == "HEARTBEAT"
        spoofer.sendto(_vehicle_bytes(1, HB, _pos(50.0)), gcs)     # first, but not the peer
        await _settle(t, 1)
        real.sendto(_vehicle_bytes(1, HB, _pos(1.0)), gcs)
        await _settle(t, 2)
        assert [getattr(m, "x", None) for m in sink.messages] == [None, 1.0]
        assert sink.stats.wrong_peer == 2 and sink.stats.before_lock == 0
    for s in (real, spoofer):
        s.close()


@pytest.mark.asyncio
async def test_tcp_client_waits_for_the_server_then_reconnects_after_a_drop():
    server_sock = socket.socket()
    server_sock.bind(("127.0.0.1", 0))
    port = server_sock.getsockname()[1]
    server_sock.close()                                  # nobody listens yet
    conns: list[asyncio.StreamWriter] = []

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        conns.append(writer)
        data = Codec(1).encode([HB, _pos(float(len(conns)))])
        try:
            for k in range(len(data)):                   # one byte per write: split frames
                writer.write(data[k:k + 1])
                await writer.drain()
                await asyncio.sleep(0.0005)
            await reader.read(1)
        except ConnectionError:
            pass
        finally:
            writer.close()

    async with Transports(255, None, None) as pool:
        t = await pool.get(f"tcp:127.0.0.1:{port}", "x")
        sink = _Sink()
        route = t.attach(1, sink.messages.append, sink.stats)
        assert not t.send(route, HB) and sink.stats.send_dropped == 1
        async with asyncio.timeout(5):                   # it keeps retrying (0.5 s was a
            while t.stats.connect_failures < 2:          # fixed wait: too short under load)
                await asyncio.sleep(0.02)
        assert t.stats.connects == 0
        server = await asyncio.start_server(serve, "127.0.0.1", port)
        async with asyncio.timeout(5):
            while len(sink.messages) < 2:
                await asyncio.sleep(0.02)
        conns[0].close()                                 # the server drops the connection
        async with asyncio.timeout(5):
            while len(sink.messages) < 4:
                await asyncio.sleep(0.02)
        assert [getattr(m, "x", None) for m in sink.messages] == [None, 1.0, None, 2.0]
        assert t.stats.connects == 2 and t.stats.disconnects == 1
        assert t.codec_stats.bad_frames == 0
        assert t.send(route, HB)
        server.close()
        for writer in conns:
            writer.close()
    await server.wait_closed()


@pytest.mark.asyncio
async def test_serial_over_a_pty_pair_parses_frames_split_across_reads():
    master, slave = os.openpty()
    tty.setraw(slave)
    device = os.ttyname(slave)
    try:
        async with Transports(255, None, None) as pool:
            t = await pool.get(f"{device}:57600", "x")
            with pytest.raises(ConfigError, match="at 57600 baud"):
                await pool.get(f"serial:{device}:115200", "y")
            sink = _Sink()
            route = t.attach(1, sink.messages.append, sink.stats)
            data = Codec(1).encode([HB, _pos(3.0), _pos(4.0)])
            for k in range(0, len(data), 7):
                os.write(master, data[k:k + 7])
                await asyncio.sleep(0.002)
            async with asyncio.timeout(3):
                while len(sink.messages) < 3:
                    await asyncio.sleep(0.01)
            assert [getattr(m, "x", None) for m in sink.messages] == [None, 3.0, 4.0]
            assert t.send(route, mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0,
                                                                  0, 0))
            await asyncio.sleep(0.05)
            got = Codec(1).decode(os.read(master, 1000))
            assert [m.get_type() for m in got] == ["COMMAND_LONG"]
            os.close(master)                     # the radio is unplugged
            master = -1
            async with asyncio.timeout(3):
                while t.stats.disconnects == 0:
                    await asyncio.sleep(0.01)
            assert not t.send(route, HB) and sink.stats.send_dropped == 1
    finally:
        if master >= 0:
            os.close(master)
        os.close(slave)


def test_tlog_is_one_frame_per_record_new_per_run_and_mavutil_reads_it(tmp_path):
    path = tmp_path / "run.tlog"
    path.write_bytes(b"old run" * 100)
    tx = Codec(1)
    frames = [tx.encode_one(m) for m in _frames(1, 30)]
    before = time.time()
    with TlogWriter(path) as tlog:
        for f in frames:
            tlog.write(f)
    raw = path.read_bytes()
    assert len(raw) == sum(8 + len(f) for f in frames)       # the old content is gone
    stamp = struct.unpack(">Q", raw[:8])[0] / 1e6
    assert before - 1 < stamp < time.time() + 1
    log = mavutil.mavlink_connection(str(path))
    got = []
    try:
        while (m := log.recv_match()) is not None:
            got.append(m)
    finally:
        log.close()
    assert [m.get_type() for m in got] == [m.get_type() for m in _frames(1, 30)]
    assert all(abs(m._timestamp - stamp) < 1.0 for m in got)
