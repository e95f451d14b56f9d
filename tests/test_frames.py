"""autopilot/protocol/frames.py against pymavlink: the same messages (fields, header,
buffers), the same parser state, the same packed bytes, on the lockstep link's messages."""
from __future__ import annotations

import random

from autopilot.protocol.frames import encode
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
                 (rng.randrange(2**40), f[:16], 128, 1))):
            assert encode(mav, cls, *values) == cls(*values).pack(mav)
