"""The DroneCAN fast path (autopilot/protocol/dronecan_fast.py) against the ``dronecan`` package,
bit for bit: frames, CRCs, tail bytes, float16 rounding, decoded values, reassembly errors."""
from __future__ import annotations

import random
import struct

import can
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.protocol import dronecan_codec as codec
from autopilot.protocol import dronecan_fast as fast
from benchmarks.dronecan_codec import check, same_decoding
from dronecan import transport as dt
import dronecan


def frames_key(frames):
    return [(f.arbitration_id, f.is_extended_id, bytes(f.data)) for f in frames]


def decode(frames, fast_path):
    out = list(codec.Reassembler(fast=fast_path).feed(frames))
    return out[0] if len(out) == 1 else None


def test_seeded_random_cases_are_bit_exact():
    """10,000 cases: RawCommand of every ESC count 1..20 with every transfer id 0..31 (each pair
    about 20 times), esc.Status and NodeStatus; the long form is benchmarks/dronecan_codec.py."""
    passed, failed = check(10_000, seed=14)
    assert failed == [] and passed == 10_000


def test_constants_are_dronecans():
    for name, dtid, crc in ((codec.RAW_COMMAND, fast.RAW_COMMAND_DTID, fast.RAW_COMMAND_CRC),
                            (codec.ESC_STATUS, fast.ESC_STATUS_DTID, fast.ESC_STATUS_CRC),
                            (codec.NODE_STATUS, fast.NODE_STATUS_DTID, fast.NODE_STATUS_CRC)):
        t = dronecan.TYPENAMES[name]
        assert (t.default_dtid, t.base_crc) == (dtid, crc)


def test_float16_decoding_of_every_bit_pattern():
    for bits in range(1 << 16):
        assert struct.pack("<d", fast.float_from_f16(bits)) == \
            struct.pack("<d", dt.f32_from_f16(bits)), hex(bits)


@settings(max_examples=3000, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True, width=64))
def test_float16_encoding_rounds_as_dronecan(value):
    saturated = dt.cast(value, dronecan.TYPENAMES[codec.ESC_STATUS].fields[1].type)
    assert fast.f16_from_float(value) == dt.f16_from_f32(saturated)


@settings(max_examples=1500, deadline=None)
@given(st.lists(st.integers(-10_000, 10_000), min_size=1, max_size=20), st.integers(0, 31),
       st.integers(1, 127), st.integers(0, 31))
def test_raw_command_any_values(raw, tid, node_id, priority):
    ours = codec.encode_raw_values(raw, node_id, tid, priority)
    ref = codec.reference_raw_values(raw, node_id, tid, priority)
    assert frames_key(ours) == frames_key(ref)
    assert (len(ours) == 1) == (len(raw) <= 4)          # 4 x 14 bits fit one frame's 7 bytes
    assert same_decoding(decode(ref, True), decode(ref, False))


def test_tail_bytes_and_crc_of_a_six_esc_command():
    frames = codec.encode_raw_values([819, -1638, 2457, -3276, 4096, -4915], 10, 31)
    assert [f.data[-1] for f in frames] == [0x80 | 31, 0x40 | 0x20 | 31]
    assert frames[0].arbitration_id == 8 << 24 | 1030 << 8 | 10
    payload = bytes(frames[0].data[2:-1]) + bytes(frames[1].data[:-1])
    crc = frames[0].data[0] | frames[0].data[1] << 8
    assert crc == dronecan.dsdl.common.crc16_from_bytes(payload, initial=fast.RAW_COMMAND_CRC)


def corrupt(frames, index, byte=0, mask=0x10):
    data = bytearray(frames[index].data)
    data[byte] ^= mask
    out = list(frames)
    out[index] = can.Message(arbitration_id=frames[index].arbitration_id, data=data,
                             is_extended_id=True)
    return out


def test_errors_are_counted_as_the_reference_counts_them():
    good = codec.encode_raw_values([100] * 12, 10, 3)
    status = codec.encode_esc_status(1, 21, 4, rpm=900, voltage=15.0)
    cases = [corrupt(good, 1), corrupt(status, 2), good[:1] + good[2:], good[1:],
             good[:2] + good, [good[0], good[0]] + good[1:]]
    for frames in cases:
        r_fast, r_ref = codec.Reassembler(fast=True), codec.Reassembler()
        got, want = list(r_fast.feed(frames)), list(r_ref.feed(frames))
        assert len(got) == len(want) and all(map(same_decoding, got, want))
        assert r_fast.stats == r_ref.stats and r_fast.stats.dropped + r_fast.stats.orphans


def test_other_messages_still_decode_with_dronecan():
    log = dronecan.uavcan.protocol.debug.LogMessage(source="esc", text="overheat")
    frames = codec.reference_frames(log, 30, 2, codec.PRIORITY_LOW)
    (d,) = codec.Reassembler(fast=True).feed(frames)
    assert d.name == "uavcan.protocol.debug.LogMessage" and d.source_node_id == 30
    assert bytes(d.payload.text) == b"overheat"


def test_odd_lengths_fall_back_to_dronecan():
    """A RawCommand payload no encoder makes (3 bytes) is judged by dronecan: a decode error."""
    ident = fast.can_id(8, fast.RAW_COMMAND_DTID, 10)
    frames = [can.Message(arbitration_id=ident, data=b"\x01\x02\x03\xc0", is_extended_id=True)]
    r_fast, r_ref = codec.Reassembler(fast=True), codec.Reassembler()
    assert list(r_fast.feed(frames)) == list(r_ref.feed(frames)) == []
    assert r_fast.stats == r_ref.stats and r_fast.stats.decode_errors == 1


def test_float16_encoding_over_every_float32_exponent():
    """Normals, subnormals, the overflow to +-65504 and NaN: 64 random values per exponent."""
    rng = random.Random(5)
    for exponent in range(256):
        for _ in range(64):
            bits = rng.getrandbits(1) << 31 | exponent << 23 | rng.getrandbits(23)
            value = struct.unpack("<f", struct.pack("<I", bits))[0]
            saturated = dt.cast(value, dronecan.TYPENAMES[codec.ESC_STATUS].fields[1].type)
            assert fast.f16_from_float(value) == dt.f16_from_f32(saturated), value
