"""autopilot/protocol/frames.py against pymavlink: the same messages (fields, header,
buffers), the same parser state, the same packed bytes, on the lockstep link's messages."""
from __future__ import annotations

import math
import random

from autopilot.messages import EnclosureSample, PowerSample
from autopilot.protocol.frames import encode, pack_message
from autopilot.protocol.sitl_link import (MODE_ARMED, NAN16, TICK_MESSAGES, ActuatorControlsFields,
                                          HilSensorFields, echo_flags, encode_actuators)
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


def _noisy_streams(rng: random.Random, count: int):
    """(bytes, cut): a few frames, a bit flipped or a stray byte in front now and then, read
    in two parts split at ``cut``."""
    for _ in range(count):
        data = bytearray(_frames(rng))
        if rng.random() < 0.3:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        if rng.random() < 0.2:
            data.insert(0, rng.randrange(256))
        yield bytes(data), rng.randrange(len(data) + 1)


def test_the_fast_path_decodes_what_pymavlink_decodes():
    for data, cut in _noisy_streams(random.Random(14), 2000):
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


def _random_frame(rng: random.Random, cls, mav) -> bytes:
    """A frame of ``cls`` with a random payload (trailing zeros stripped, as MAVLink 2 sends)."""
    payload = bytes(rng.randrange(256) for _ in range(cls.unpacker.size))
    if rng.random() < 0.3:
        payload = payload[:rng.randrange(1, len(payload) + 1)] + bytes(len(payload))
    payload = payload.rstrip(b"\x00") or payload[:1]
    header = bytes((mavlink.PROTOCOL_MARKER_V2, len(payload), 0, rng.randrange(256),
                    rng.randrange(256), rng.randrange(256), rng.randrange(256),
                    cls.id & 0xFF, cls.id >> 8 & 0xFF, cls.id >> 16))
    crc = mavlink.x25crc(header[1:] + payload + bytes((cls.crc_extra,))).crc
    return header + payload + bytes((crc & 0xFF, crc >> 8))


def test_every_message_of_the_dialect_decodes_as_pymavlink_decodes_it():
    """Every class pymavlink's parser knows (the decoded messages are built from the first of
    a class where its constructor only stores its values): random payloads, three frames at a
    time, each class many times; compared attribute by attribute (reprs: NaNs)."""
    rng = random.Random(2026)
    classes = list(mavlink.mavlink_map.values())
    for _ in range(1500):
        data = b"".join(_random_frame(rng, rng.choice(classes), None) for _ in range(3))
        expected = new_parser(1, 1).parse_buffer(data) or []
        got, bad = parse(new_parser(1, 1), data)
        assert bad == 0 and len(got) == len(expected) == 3
        assert [repr(_signature(m)) for m in got] == [repr(_signature(m)) for m in expected]


_LIGHT_NAMES = {"HIL_SENSOR": mavlink.MAVLink_hil_sensor_message.fieldnames,
                "HIL_ACTUATOR_CONTROLS": mavlink.MAVLink_hil_actuator_controls_message.fieldnames}


def _fields(m) -> str:
    """A message's type and field values (repr: NaNs compare), light or pymavlink's."""
    names = _LIGHT_NAMES.get(m.get_type()) or m.get_fieldnames()
    return repr((m.get_type(), [getattr(m, n) for n in names]))


def test_the_lockstep_links_take_the_tick_messages_light_with_pymavlinks_values():
    """A lockstep link (TICK_MESSAGES) decodes HIL_SENSOR and HIL_ACTUATOR_CONTROLS to their
    fields alone, the other messages as before: every value as pymavlink decodes it, the
    parser state the same, over the cuts, flipped bits and stray bytes of the first test."""
    for data, cut in _noisy_streams(random.Random(93), 2000):
        ref, fast = new_parser(1, 1), new_parser(1, 1)
        expected, got = [], []
        for part in (data[:cut], data[cut:]):
            expected += ref.parse_buffer(part) or []
            got += parse(fast, part, TICK_MESSAGES)[0]
        expected = [m for m in expected if m.get_type() != "BAD_DATA"]
        assert [_fields(m) for m in got] == [_fields(m) for m in expected]
        assert _state(fast) == _state(ref)
    mav = new_parser(1, 200)
    frames = (mav.hil_sensor_encode(5000, *[0.5] * 13, 0x1FFF, 0).pack(mav)
              + mav.hil_actuator_controls_encode(5000, [0.25] * 16, 128, 1).pack(mav))
    assert [type(m) for m in parse(new_parser(1, 1), frames, TICK_MESSAGES)[0]] == \
        [HilSensorFields, ActuatorControlsFields]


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


_INTS = {"int8_t": 8, "uint8_t": 8, "int16_t": 16, "uint16_t": 16, "int32_t": 32,
         "uint32_t": 32, "int64_t": 64, "uint64_t": 64}


def _random_field(rng: random.Random, kind: str):
    if kind in ("float", "double"):
        return rng.choice([0.0, -0.0, float("nan"), float("inf"), rng.uniform(-1e6, 1e6)])
    bits = _INTS[kind]
    lo = -2 ** (bits - 1) if kind.startswith("int") else 0
    return rng.choice([0, lo, rng.randrange(lo, lo + 2 ** bits)])


def test_pack_message_packs_what_pymavlink_packs_for_every_numeric_message():
    """The ground-station link's packing (GcsLink.queue): every class of the dialect, random
    values of each field's type (arrays, extensions, zeros to strip), against ``pack``;
    messages with string fields go to pymavlink itself, a signing link too."""
    rng = random.Random(1414)
    mav, ref = new_parser(1, 1), new_parser(1, 1)
    classes = list(mavlink.mavlink_map.values())
    for _ in range(3000):
        cls = rng.choice(classes)
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        if "char" in cls.fieldtypes:
            values = None
        else:
            values = [[_random_field(rng, kind) for _ in range(lengths[name])]
                      if lengths[name] else _random_field(rng, kind)
                      for name, kind in zip(cls.fieldnames, cls.fieldtypes)]
        if values is None:
            continue
        mav.seq = ref.seq = rng.randrange(256)
        assert pack_message(mav, cls(*values)) == cls(*values).pack(ref), cls.msgname
    signed = new_parser(1, 1)
    signed.signing.secret_key, signed.signing.sign_outgoing = bytes(32), True
    msg = mavlink.MAVLink_attitude_message(1, 0.5, 0.25, 0.125, 0.0, 0.0, 0.0)
    assert len(pack_message(signed, msg)) == len(msg.pack(new_parser(1, 1))) + 13


def test_the_lockstep_answer_and_echo_are_pymavlinks_bytes():
    """encode_actuators: HIL's controls and the bus modes' echo (NAN16, packed from kept
    bytes), disarmed (mode 0: the trailing zero stripped) or armed, against pymavlink."""
    rng = random.Random(16)
    mav, ref = new_parser(1, 1), new_parser(1, 1)
    for _ in range(2000):
        t_us, mode = rng.randrange(2**40), rng.choice([0, MODE_ARMED])
        flags = echo_flags(rng.choice([None, rng.randrange(256)]))
        controls = NAN16 if rng.random() < 0.5 else [rng.uniform(-1, 1) for _ in range(16)]
        mav.seq = ref.seq = rng.randrange(256)
        assert encode_actuators(mav, t_us, controls, mode, flags) == \
            mavlink.MAVLink_hil_actuator_controls_message(t_us, list(controls), mode,
                                                          flags).pack(ref)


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
