"""autopilot/protocol/frames.py against pymavlink: the same messages (fields, header,
buffers), the same parser state, the same packed bytes, on the lockstep link's messages."""
from __future__ import annotations

import math
import random

from autopilot.messages import EnclosureSample, PowerSample
from autopilot.protocol.frames import encode
from autopilot.protocol.sitl_link import SensorEncoder
from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.protocol.transport import new_parser, parse


def _frames(rng: random.Random) -> bytes:
    mav = new_parser(1, 200)
    f = [rng.uniform(-1e3, 1e3) for _ in range(21)]
    msgs = [mav.hil_sensor_encode(rng.randrange(2**40), *f[:13], rng.randrange(2**13), 0),
            mav.odometry_encode(rng.randrange(2**40), 1, 12, *f[:3], f[:4], *f[3:9], f[:21],
                                [0.0] * 21, 0, 0, rng.randrange(-1, 101)),
            mav.named_value_int_encode(rng.randrange(2**32), b"LEAK", rng.randrange(2)),
            mav.battery_status_encode(0, 0, 1, 32767, [rng.randrange(65536)] * 10, -1, 5, -1, -1),
            mav.hil_actuator_controls_encode(rng.randrange(2**40), f[:16], 128, 1)]
    rng.shuffle(msgs)
    return b"".join(m.pack(mav) for m in msgs[:rng.randrange(1, len(msgs) + 1)])


def _signature(m) -> tuple:
    """Everything of a message: its class, every attribute in the order it was set (the header
    as its attributes), the buffers as bytes."""
    attributes = [(k, vars(v) if k == "_header" else bytes(v) if k == "_msgbuf" else v)
                  for k, v in vars(m).items()]
    return (type(m), list(vars(m.get_header())), attributes)


def _state(mav) -> tuple:
    return (mav.total_bytes_received, mav.total_packets_received, mav.total_receive_errors,
            bytes(mav.buf[mav.buf_index:]), mav.expected_length)


def test_the_fast_path_decodes_what_pymavlink_decodes():
    rng = random.Random(14)
    for _ in range(2000):
        data = bytearray(_frames(rng))
        if rng.random() < 0.3:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        if rng.random() < 0.2:
            data.insert(0, rng.randrange(256))
        data = bytes(data)
        cut = rng.randrange(len(data) + 1)
        ref, fast = new_parser(1, 1), new_parser(1, 1)
        expected, got, bad = [], [], 0
        for part in (data[:cut], data[cut:]):
            expected += ref.parse_buffer(part) or []
            good, n = parse(fast, part)
            got += good
            bad += n
        assert [_signature(m) for m in got] == \
            [_signature(m) for m in expected if m.get_type() != "BAD_DATA"]
        assert bad == sum(len(m.get_msgbuf()) for m in expected if m.get_type() == "BAD_DATA")
        assert _state(fast) == _state(ref)


def test_a_signed_link_is_left_to_pymavlink():
    mav = new_parser(1, 1)
    mav.signing.secret_key = bytes(32)
    frame = mavlink.MAVLink(None, 1, 200).heartbeat_encode(12, 3, 0, 0, 0).pack(new_parser(1, 2))
    assert parse(mav, frame)[0] == []       # unsigned, and no allow_unsigned_callback: refused


def test_encode_packs_what_pymavlink_packs():
    rng = random.Random(41)
    mav = new_parser(1, 200)
    for _ in range(2000):
        f = [rng.choice([0.0, -0.0, float("nan"), rng.uniform(-1e3, 1e3)]) for _ in range(21)]
        mav.seq = rng.randrange(256)
        for cls, values in (
                (mavlink.MAVLink_hil_sensor_message,
                 (rng.randrange(2**40), *f[:13], rng.randrange(2**13), rng.randrange(2))),
                (mavlink.MAVLink_odometry_message,
                 (rng.randrange(2**40), 1, 12, *f[:3], f[:4], *f[3:9], f[:21], [0.0] * 21, 0, 0,
                  rng.randrange(-1, 101))),
                (mavlink.MAVLink_hil_gps_message,
                 (rng.randrange(2**40), 3, rng.randrange(-2**31, 2**31), 5, 6, 7, 65535, 65535,
                  0, 0, 0, 65535, 10, 0, 0)),
                (mavlink.MAVLink_hil_actuator_controls_message,
                 (rng.randrange(2**40), f[:16], 128, 1)),
                (mavlink.MAVLink_battery_status_message,
                 (0, 0, 1, 32767, [rng.randrange(65536) for _ in range(10)],
                  rng.randrange(-32767, 32768), rng.randrange(2**31), -1, -1, 0, 0,
                  [0, 0, 0, 0], 0, 0)),
                (mavlink.MAVLink_scaled_pressure_message,
                 (rng.randrange(2**32), f[0], 0.0, rng.randrange(-32767, 32768), 0)),
                (mavlink.MAVLink_hil_state_quaternion_message,
                 (rng.randrange(2**40), f[:4], 0.0, 0.0, f[4], rng.randrange(-2**31, 2**31),
                  rng.randrange(-2**31, 2**31), rng.randrange(-2**31, 2**31),
                  *[rng.randrange(-2**15, 2**15) for _ in range(3)], 0, 0, 0, 0, 0))):
            assert encode(mav, cls, *values) == cls(*values).pack(mav)


def test_the_sitl_encoders_board_and_truth_messages_are_pymavlinks_bytes():
    """SensorEncoder's BATTERY_STATUS, SCALED_PRESSURE, HIL_STATE_QUATERNION (frames.encode)
    against the same fields through pymavlink's ``*_encode(...).pack``."""
    enc = SensorEncoder(new_parser(1, 200), 36.0, 120.0)
    ref = new_parser(1, 200)
    rng = random.Random(7)
    for _ in range(500):
        t = rng.uniform(0.0, 1e4)
        p = PowerSample(rng.uniform(0, 70), rng.uniform(-400, 400), rng.uniform(0, 3e9))
        volts = [int(min(65534, max(0, round(p.voltage_v * 1e3))))] + [65535] * 9
        assert enc.power(p) == ref.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LION, 32767, volts,
            int(min(32767, max(-32767, round(p.current_a * 100.0)))),
            int(min(2**31 - 1, max(0, p.consumed_mah))), -1, -1).pack(ref)
        e = EnclosureSample(rng.uniform(5e4, 2e5), rng.uniform(-10, 90))
        assert enc.enclosure(e, t) == ref.scaled_pressure_encode(
            int(round(t * 1e3)) & 0xFFFFFFFF, e.pressure_pa / 100.0, 0.0,
            int(round(e.temperature_c * 100.0))).pack(ref)
        eta = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(0, 30), rng.uniform(-3, 3))
        nu = tuple(rng.uniform(-2, 2) for _ in range(4))
        lat, lon, _ = enc.home.to_geodetic(eta[0], eta[1])
        c, s = math.cos(eta[3]), math.sin(eta[3])
        assert enc.truth(t, eta, nu) == ref.hil_state_quaternion_encode(
            int(round(t * 1e6)), [math.cos(eta[3] / 2), 0.0, 0.0, math.sin(eta[3] / 2)], 0.0,
            0.0, nu[3], int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(-eta[2] * 1000)),
            int(round((c * nu[0] - s * nu[1]) * 100)), int(round((s * nu[0] + c * nu[1]) * 100)),
            int(round(nu[2] * 100)), 0, 0, 0, 0, 0).pack(ref)
