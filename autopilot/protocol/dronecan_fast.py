"""Hand-written DroneCAN codec for the three messages of the thruster hot path.

Why by hand: the ``dronecan`` package's DSDL codec is generic pure Python (every field goes
through strings of '0'/'1' characters), ~50 us a message; these three are sent and decoded on
every control tick on both sides of the bus. Here each is packed with ``struct`` where its fields
are byte aligned and with int shifts where they are not, the transfer CRC is ``binascii``'s
CRC-16-CCITT (C code). ``dronecan`` stays the reference: tests/test_dronecan_fast.py and
``benchmarks/dronecan_codec.py`` check every byte and every decoded value against it, and
everything else on a bus is still decoded by it (``dronecan_codec.Reassembler``).

DroneCAN (UAVCAN v0) rules followed, as ``dronecan`` 1.0 implements them for classic CAN:

- bit stream: fields in DSDL order, each byte filled from its most significant bit; a field wider
  than 8 bits goes least significant byte first, its top ``bits % 8`` bits last;
- saturated casts: integers and float16 are clamped to their type's range (float16 to +-65504,
  NaN kept); float16 rounds as libuavcan's ``f16_from_f32`` (through float32, then its own
  rounding), which is not IEEE round-half-even;
- tail array optimisation: RawCommand's ``int14[<=20] cmd`` is the message's last field, so it
  has no length prefix on classic CAN, single-frame or multi-frame alike; the receiver takes 14-bit
  items while at least 8 bits are left;
- a payload over 7 bytes is a multi-frame transfer: the CRC-16-CCITT of the payload seeded with
  the data type's signature CRC goes first (little endian), then 7 bytes per frame; each frame ends
  with the tail byte: start of transfer 0x80, end 0x40, toggle 0x20 (0 on the first frame),
  transfer id 0..31;
- message CAN id (29 bits): priority << 24 | data type id << 8 | source node id (1..127).
"""
from __future__ import annotations

import binascii
import struct
from typing import Callable, Final, NamedTuple, Sequence

RAW_COMMAND_DTID: Final = 1030
ESC_STATUS_DTID: Final = 1034
NODE_STATUS_DTID: Final = 341
# CRC-16-CCITT of each data type's 64-bit signature (dronecan's ``base_crc``): the seed of its
# multi-frame transfer CRC
RAW_COMMAND_CRC: Final = 0xE4B8
ESC_STATUS_CRC: Final = 0x1591
NODE_STATUS_CRC: Final = 0xBE5F

MAX_FRAME_PAYLOAD: Final = 7  # classic CAN: 8 bytes, the last one the tail byte
RAW_COMMAND_MAX_ESCS: Final = 20
INT14_MIN: Final = -8192
INT14_MAX: Final = 8191
INT18_MIN: Final = -131072
INT18_MAX: Final = 131071
UINT32_MAX: Final = 0xFFFFFFFF
FLOAT16_MAX: Final = 65504.0
ESC_STATUS_BYTES: Final = 14  # 110 bits
NODE_STATUS_BYTES: Final = 7  # 56 bits

_F32: Final = struct.Struct("<f")
_U32: Final = struct.Struct("<I")
_F16: Final = struct.Struct("<e")
_U16: Final = struct.Struct("<H")
_STATUS_HEAD: Final = struct.Struct("<IHHH")   # error_count, voltage, current, temperature
_NODE_STATUS: Final = struct.Struct("<IBH")    # uptime_sec, health|mode|sub_mode, vendor code
_FIRST_OF_TWO: Final = struct.Struct("<H5sB")  # transfer CRC, 5 payload bytes, tail byte
_BYTE: Final = [bytes((b,)) for b in range(256)]


class RawCommand(NamedTuple):
    cmd: tuple[int, ...]


class EscStatus(NamedTuple):
    error_count: int
    voltage: float
    current: float
    temperature: float
    rpm: int
    power_rating_pct: int
    esc_index: int


class NodeStatus(NamedTuple):
    uptime_sec: int
    health: int
    mode: int
    sub_mode: int
    vendor_specific_status_code: int


# what a NamedTuple's interpreted constructor and ``_make`` end in (serial_frames.new_tuple):
# the decoders, which have exactly the fields, call it
new_tuple: Final = tuple.__new__


# ------------------------------------------------------------------------------ transfer layer

def can_id(priority: int, dtid: int, node_id: int) -> int:
    """The 29-bit id of a message frame from a (non-anonymous) node."""
    return (priority & 0x1F) << 24 | dtid << 8 | node_id


# transfer_crc(payload, base_crc): the CRC-16-CCITT (poly 0x1021, no reflection) of a
# multi-frame transfer seeded with the data type's signature CRC; binascii's crc_hqx is exactly
# that, in C, and bound here without a wrapper (a Python call costs more than the CRC)
transfer_crc: Final[Callable[[bytes, int], int]] = binascii.crc_hqx


def split_transfer(payload: bytes, transfer_id: int, base_crc: int) -> list[bytes]:
    """The data of each frame of one transfer, tail bytes included."""
    tid = transfer_id & 0x1F
    if len(payload) <= MAX_FRAME_PAYLOAD:
        return [payload + _BYTE[0xC0 | tid]]
    crc = transfer_crc(payload, base_crc)
    if len(payload) <= 2 * MAX_FRAME_PAYLOAD - 2:
        # two frames (a RawCommand of up to 6 ESCs, an esc.Status): one struct call, no loop
        return [_FIRST_OF_TWO.pack(crc, payload, 0x80 | tid),
                payload[MAX_FRAME_PAYLOAD - 2:] + _BYTE[0x60 | tid]]
    buf = _BYTE[crc & 0xFF] + _BYTE[crc >> 8] + payload
    out = [buf[:MAX_FRAME_PAYLOAD] + _BYTE[0x80 | tid]]
    k, toggle = MAX_FRAME_PAYLOAD, 0x20
    while len(buf) - k > MAX_FRAME_PAYLOAD:
        out.append(buf[k:k + MAX_FRAME_PAYLOAD] + _BYTE[toggle | tid])
        k += MAX_FRAME_PAYLOAD
        toggle ^= 0x20
    out.append(buf[k:] + _BYTE[0x40 | toggle | tid])
    return out


# ------------------------------------------------------------------------------ float16

def f16_from_float(value: float) -> int:
    """libuavcan's (and dronecan's) float -> float16 bits, after the saturated cast."""
    if value > FLOAT16_MAX:
        value = FLOAT16_MAX
    elif value < -FLOAT16_MAX:
        value = -FLOAT16_MAX
    u = _U32.unpack(_F32.pack(value))[0]
    sign = u & 0x80000000
    u ^= sign
    if u > 0x7F800000:                       # NaN (an infinity cannot pass the cast)
        out = 0x7FFF
    elif u >= 113 << 23:
        # a float16 normal: the float32 scaling below is exact, a shift of the exponent
        out = (min((u & 0xFFFFF000) - (112 << 23) + 0x1000, 31 << 23) >> 13) & 0xFFFF
    else:
        # drop 12 mantissa bits, scale by 2**-112 in float32, add the rounding bias back
        scaled = _F32.unpack(_U32.pack(u & 0xFFFFF000))[0] * 2.0 ** -112
        u = _U32.unpack(_F32.pack(scaled))[0] + 0x1000
        out = (min(u, 31 << 23) >> 13) & 0xFFFF
    return out | sign >> 16


def float_from_f16(bits: int) -> float:
    """float16 bits -> float, as dronecan's ``f32_from_f16`` (a NaN keeps its payload)."""
    if bits & 0x7C00 == 0x7C00 and bits & 0x3FF:
        return _F32.unpack(_U32.pack((bits & 0x8000) << 16 | 0x7F800000 | (bits & 0x3FF) << 13))[0]
    return _F16.unpack(_U16.pack(bits))[0]        # exact, as dronecan's for every non-NaN


# ------------------------------------------------------------------------------ messages

def _sat(value: int, lo: int, hi: int) -> int:
    return lo if value < lo else hi if value > hi else value


def _int14_tables() -> tuple[list[int], list[int]]:
    """value + 8192 -> its 14 bits in stream order (low byte, then the top 6), and back."""
    to_bits, from_bits = [0] * 16384, [0] * 16384
    for v in range(INT14_MIN, INT14_MAX + 1):
        u = v & 0x3FFF
        bits = (u & 0xFF) << 6 | u >> 8
        to_bits[v - INT14_MIN] = bits
        from_bits[bits] = v
    return to_bits, from_bits


# tables: a lookup is several times faster than the shifts and the sign fix done per item
_INT14_TABLES: Final = _int14_tables()
_INT14_TO_BITS: Final = _INT14_TABLES[0]
_INT14_FROM_BITS: Final = _INT14_TABLES[1]
# ESC count -> (payload bytes, pad bits)
_RAW_COMMAND_SIZE: Final = [((14 * n + 7) >> 3, -14 * n % 8)
                             for n in range(RAW_COMMAND_MAX_ESCS + 1)]


# payload length -> how many ESCs it holds (the tail array's items that fit)
_RAW_COMMAND_COUNT: Final = {_RAW_COMMAND_SIZE[n][0]: n for n in range(1, RAW_COMMAND_MAX_ESCS + 1)}


def pack_raw_command(raw: Sequence[int]) -> bytes:
    """``int14[<=20] cmd`` (at most 20 ints, saturated to -8192..8191), tail-array optimised:
    14 bits per ESC, zero padded to a byte."""
    table = _INT14_TO_BITS
    acc = 0
    for v in raw:
        acc = acc << 14 | table[(0 if v < 0 else 16383) if v < -8192 or v > 8191 else v + 8192]
    nbytes, pad = _RAW_COMMAND_SIZE[len(raw)]
    return (acc << pad).to_bytes(nbytes, "big")


def unpack_raw_command(payload: bytes) -> RawCommand | None:
    """None for a length no RawCommand packs to (left to the reference decoder). Each item is
    read from the three bytes it lies in: small integers, which compiled code keeps native
    (the payload as one big integer took a heap integer at every shift, and seven bytes at a
    time as one integer, int.from_bytes a Python call each, cost half as much again)."""
    n = _RAW_COMMAND_COUNT.get(len(payload), 0)
    if not n:
        return None
    data = payload + b"\0\0"
    table = _INT14_FROM_BITS
    cmd = []
    bit = 0
    for _ in range(n):
        i = bit >> 3
        window = data[i] << 16 | data[i + 1] << 8 | data[i + 2]
        cmd.append(table[window >> (10 - (bit & 7)) & 0x3FFF])
        bit += 14
    return new_tuple(RawCommand, (tuple(cmd),))


def pack_esc_status(error_count: int, voltage: float, current: float, temperature: float,
                    rpm: int, power_rating_pct: int, esc_index: int) -> bytes:
    head = _STATUS_HEAD.pack(_sat(error_count, 0, UINT32_MAX), f16_from_float(voltage),
                             f16_from_float(current), f16_from_float(temperature))
    r = _sat(rpm, INT18_MIN, INT18_MAX) & 0x3FFFF
    # int18 as 8 + 8 + 2 bits, least significant byte first; then uint7, uint5, 2 pad bits
    tail = ((r & 0xFF) << 10 | (r >> 8 & 0xFF) << 2 | r >> 16) << 12 \
        | _sat(power_rating_pct, 0, 127) << 5 | _sat(esc_index, 0, 31)
    return head + (tail << 2).to_bytes(4, "big")


def unpack_esc_status(payload: bytes) -> EscStatus | None:
    if len(payload) < ESC_STATUS_BYTES:
        return None
    errors, voltage, current, temperature = _STATUS_HEAD.unpack_from(payload)
    t = int.from_bytes(payload[10:14], "big") >> 2
    c = t >> 12
    r = (c & 0x3) << 16 | (c >> 2 & 0xFF) << 8 | c >> 10
    return new_tuple(EscStatus, (errors, float_from_f16(voltage), float_from_f16(current),
                                 float_from_f16(temperature), r - ((r & 0x20000) << 1),
                                 t >> 5 & 0x7F, t & 0x1F))


def pack_node_status(uptime_sec: int, health: int, mode: int, sub_mode: int,
                     vendor_specific_status_code: int) -> bytes:
    return _NODE_STATUS.pack(_sat(uptime_sec, 0, UINT32_MAX),
                             _sat(health, 0, 3) << 6 | _sat(mode, 0, 7) << 3 | _sat(sub_mode, 0, 7),
                             _sat(vendor_specific_status_code, 0, 0xFFFF))


def unpack_node_status(payload: bytes) -> NodeStatus | None:
    if len(payload) < NODE_STATUS_BYTES:
        return None
    uptime, modes, vendor = _NODE_STATUS.unpack_from(payload)
    return new_tuple(NodeStatus, (uptime, modes >> 6, modes >> 3 & 0x7, modes & 0x7, vendor))
