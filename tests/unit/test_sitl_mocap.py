"""Mocap wire format (drca_common/mocap_wire.py) and the emulator's frame conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drca_common.mocap_wire import MAX_BODIES, decode_frame, encode_frame
from gcs.settings import ENU_TO_NED
from sitl_mock.config import MocapConfig
from sitl_mock.mocap import MocapEmulator, body_quat_mocap, ned_to_mocap, ned_to_mocap_rotation


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector v by unit quaternion q [w, x, y, z]."""
    w, x, y, z = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return r @ v


def test_wire_byte_literal():
    data = encode_frame(7, 1_000_000, np.array([3]), np.array([[1.0, 2.0, 0.5]]),
                        np.array([[1.0, 0.0, 0.0, 0.0]]))
    assert data == bytes.fromhex(
        "44524d43" "01" "00" "0100" "07000000" "40420f0000000000"  # header
        "0300" "0100" "0000803f" "00000040" "0000003f"              # id, tracked, x y z
        "0000803f" "00000000" "00000000" "00000000")                # w x y z


def test_wire_roundtrip():
    rng = np.random.default_rng(1)
    ids = np.arange(1, 6)
    pos = rng.normal(size=(5, 3)) * 10
    quat = rng.normal(size=(5, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    tracked = np.array([True, False, True, True, True])
    frame = decode_frame(encode_frame(2**32 + 5, 123456789, ids, pos, quat, tracked))
    assert frame.frame_number == 5 and frame.timestamp_us == 123456789
    assert frame.body_id.tolist() == ids.tolist()
    assert frame.pos_m == pytest.approx(pos, abs=1e-5)
    assert frame.quat_wxyz == pytest.approx(quat, abs=1e-6)
    assert frame.tracked.tolist() == tracked.tolist()


@pytest.mark.parametrize("data", [b"", b"DRMC", b"XXXX" + bytes(16),
                                  encode_frame(1, 0, np.array([1]), np.zeros((1, 3)),
                                               np.zeros((1, 4)))[:-1],
                                  b"DRMC\x02" + bytes(15)])
def test_decode_rejects_bad_datagrams(data):
    with pytest.raises(ValueError):
        decode_frame(data)


def test_encode_checks_shapes_and_size():
    with pytest.raises(ValueError, match="expected body_id"):
        encode_frame(0, 0, np.array([1, 2]), np.zeros((1, 3)), np.zeros((2, 4)))
    n = MAX_BODIES + 1
    with pytest.raises(ValueError, match="do not fit"):
        encode_frame(0, 0, np.arange(n), np.zeros((n, 3)), np.zeros((n, 4)))


def test_ned_to_mocap_is_enu_from_the_origin():
    pos = np.array([[1.0, 2.0, -3.0]])  # 1 north, 2 east, 3 up
    assert ned_to_mocap(pos, 0.0, np.zeros(3))[0] == pytest.approx([2.0, 1.0, 3.0])
    # mocap origin 10 m north: the vehicle is 9 m south of it
    assert ned_to_mocap(pos, 0.0, np.array([10.0, 0, 0]))[0] == pytest.approx([2.0, -9.0, 3.0])
    # mocap x axis turned 90 deg counter-clockwise (points north): east shows as -y
    assert ned_to_mocap(np.array([[0.0, 1.0, 0.0]]), 90.0, np.zeros(3))[0] == \
        pytest.approx([0.0, -1.0, 0.0], abs=1e-12)


def test_ground_station_inverse_is_rotation_transpose_plus_origin():
    rng = np.random.default_rng(0)
    pos, origin = rng.normal(size=(4, 3)), np.array([3.0, -2.0, 0.5])
    r = ned_to_mocap_rotation(37.0)
    back = ned_to_mocap(pos, 37.0, origin) @ r + origin  # gcs: R^T p_mocap + offset
    assert back == pytest.approx(pos)
    assert ned_to_mocap_rotation(0.0).T == pytest.approx(np.array(ENU_TO_NED))


def test_body_axes_follow_a_turned_mocap_frame():
    q = body_quat_mocap(np.zeros(1), np.zeros(1), np.zeros(1), 90.0)[0]  # heading north
    assert rotate(q, np.array([1.0, 0, 0])) == pytest.approx([1.0, 0, 0], abs=1e-12)  # = +x


@pytest.mark.parametrize(("yaw_deg", "forward_enu"), [(0, [0, 1, 0]), (90, [1, 0, 0]),
                                                      (180, [0, -1, 0]), (-90, [-1, 0, 0])])
def test_body_axes_in_mocap_frame(yaw_deg, forward_enu):
    q = body_quat_mocap(np.zeros(1), np.zeros(1), np.array([math.radians(yaw_deg)]), 0.0)[0]
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert rotate(q, np.array([1.0, 0, 0])) == pytest.approx(forward_enu, abs=1e-12)
    assert rotate(q, np.array([0, 0, 1.0])) == pytest.approx([0, 0, 1], abs=1e-12)  # z up


def test_nose_down_pitch_points_forward_axis_down():
    q = body_quat_mocap(np.zeros(1), np.array([-0.3]), np.zeros(1), 0.0)[0]
    fwd = rotate(q, np.array([1.0, 0, 0]))
    assert fwd[2] < 0 and fwd[1] > 0  # heading north, nose below horizon


def test_emulator_noise_drop_and_frame_numbers():
    cfg = MocapConfig(("127.0.0.1", 1), noise_std_m=0.01, drop_prob=0.3, seed=3)
    emu = MocapEmulator(cfg, np.array([1, 2]))
    pos = np.array([[1.0, 2.0, -1.0], [0.0, 0.0, 0.0]])
    z = np.zeros(2)
    frames = [emu.frame(k, pos, z, z, z) for k in range(1000)]
    got = [decode_frame(f) for f in frames if f is not None]
    assert 600 < len(got) < 800 and emu.dropped == 1000 - len(got)
    numbers = [f.frame_number for f in got]
    assert numbers == sorted(numbers) and numbers[-1] <= 1000
    err = np.array([f.pos_m[0] - [2.0, 1.0, 1.0] for f in got])
    assert err.std() == pytest.approx(0.01, rel=0.1) and abs(err.mean()) < 0.002
    again = MocapEmulator(cfg, np.array([1, 2]))
    assert again.frame(0, pos, z, z, z) == frames[0]  # seeded


@pytest.mark.parametrize("speedup", [1.0, 0.5])
def test_frames_of_a_starved_simulator_carry_its_state_to_their_own_time(speedup):
    """The physics stalled (its newest state is 40 ms old at each frame): frames still move with
    the body, stamped at their own time; one pose under advancing timestamps would look like a
    frozen body to the daemon's velocity monitor (an alarm on every vehicle at once). At
    --speedup 0.5 a loop second is half a simulated one: the body moves half as far, and the
    frames are stamped in simulated time, so the velocity they give is the body's (stamped in
    loop time it was half of it: every vehicle's velocity monitor alarmed)."""
    from sitl_mock.mocap import MocapPublisher

    class Loop:
        t = 0.0

        def time(self) -> float:
            return self.t

    state = (0.0, np.array([[0.0, 0.0, -1.0]]), np.array([[1.0, 0.0, 0.0]]),
             *(np.zeros(1),) * 3)
    pub = MocapPublisher(MocapConfig(("127.0.0.1", 1), latency_s=0.0, noise_std_m=0.0),
                         np.array([1]), lambda: state, speedup)
    sent: list[bytes] = []
    pub._send = sent.append                       # no socket: the frames themselves
    loop = Loop()
    for loop.t in (0.01, 0.02, 0.03, 0.04):
        pub._publish(loop)                        # type: ignore[arg-type]
    frames = [decode_frame(f) for f in sent]
    stamps_s = np.array([f.timestamp_us for f in frames]) * 1e-6
    np.testing.assert_allclose(stamps_s, np.array([0.01, 0.02, 0.03, 0.04]) * speedup)
    north = np.array([f.pos_m[0] @ np.asarray(ENU_TO_NED)[0] for f in frames])
    np.testing.assert_allclose(np.diff(north), 0.01 * speedup, atol=1e-6)   # 1 m/s, 10 ms
    np.testing.assert_allclose(np.diff(north) / np.diff(stamps_s), 1.0, rtol=1e-3)
