"""The thruster board's framed protocol (docs/serial_protocol.md), both directions: the
autopilot's COMMAND and the board's STATUS, ACK and NACK.

The vehicle pairs a Raspberry Pi (the autopilot) with an MK66 microcontroller driving the ESCs.
Frame: ``A5 | LEN | SEQ | TYPE | PAYLOAD[LEN] | CRC16 (LE)``, the CRC being CRC-16/CCITT-FALSE
over LEN..PAYLOAD. Pure encoders and a never-raising streaming parser; the driver over a port
is autopilot/outputs/serial_link.py, the board stand-in sitl/thruster_board.py.
"""
from __future__ import annotations

import binascii
import struct
from typing import Final, NamedTuple, Sequence, Union

from autopilot.scalars import isfinite, unit_clip

# Final: compiled, a constant in the code rather than a lookup in the module's dict
START: Final = 0xA5
HEADER_LEN: Final = 4  # start, length, sequence, type
CRC_LEN: Final = 2
MAX_PAYLOAD: Final = 255
MAX_FRAME: Final = HEADER_LEN + MAX_PAYLOAD + CRC_LEN

MSG_COMMAND: Final = 0x01  # autopilot -> board
MSG_STATUS: Final = 0x02   # board -> autopilot
MSG_ACK: Final = 0x03      # either way, optional
MSG_NACK: Final = 0x04     # either way, optional

CMD_FLAG_ARMED: Final = 0x01       # COMMAND flags bit 0
BOARD_FLAG_WATCHDOG: Final = 0x01  # STATUS board flags bit 0: the 250 ms command watchdog tripped

# STATUS per-thruster fault bits (board-defined meaning; these are the suggested ones)
FAULT_OVERCURRENT = 0x01
FAULT_OVERTEMP = 0x02
FAULT_STALL = 0x04
FAULT_UNDERVOLTAGE = 0x08
FAULT_ESC_NO_RESPONSE = 0x10

# NACK reasons
NACK_BAD_LENGTH = 1       # payload length does not match the type / count
NACK_UNKNOWN_TYPE = 2
NACK_BAD_COUNT = 3        # COMMAND count differs from the board's thruster count
NACK_BUSY = 4

SCALE: Final = 32767
WATCHDOG_S = 0.25         # the board zeroes its thrusters after this long without a COMMAND

_THRUSTER_STATUS: Final = struct.Struct("<hHHbB")  # rpm, mV, mA, temperature_C, faults
_HEADER: Final = struct.Struct("<BBBB")            # start, length, sequence, type
_CRC_LE: Final = struct.Struct("<H")
_COMMAND_LAYOUTS: Final[dict[int, struct.Struct]] = {}  # thruster count -> COMMAND payload
_COMMAND_FRAMES: Final[dict[int, struct.Struct]] = {}  # thruster count -> COMMAND to its CRC
BAD: Final = -1    # FrameParser._check: no frame here
MORE: Final = 0    # FrameParser._check: the header is not all there yet
MAX_COMMAND_THRUSTERS = (MAX_PAYLOAD - 2) // 2              # 126
MAX_STATUS_THRUSTERS = (MAX_PAYLOAD - 2) // _THRUSTER_STATUS.size   # 31


# ---------------------------------------------------------------------------------- CRC

def crc16_ccitt_false(data: Union[bytes, bytearray, memoryview], crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor: the standard
    library's ``binascii.crc_hqx`` (C) is that CRC with the init given.

    Check value: ``crc16_ccitt_false(b"123456789") == 0x29B1``.
    """
    return binascii.crc_hqx(data, crc)


# ---------------------------------------------------------------------------------- frames

def encode_frame(seq: int, msg_type: int, payload: bytes) -> bytes:
    """One frame around ``payload`` (at most 255 bytes); ``seq`` is taken modulo 256."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    frame = _HEADER.pack(START, len(payload), seq & 0xFF, msg_type & 0xFF) + payload
    return frame + _CRC_LE.pack(crc16_ccitt_false(frame[1:]))


def command_to_int16(value: float) -> int:
    """-1..1 -> -32767..32767; out of range clipped, non-finite (NaN, +-inf) zeroed."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return 0
    return finite_to_int16(v) if isfinite(v) else 0


def finite_to_int16(v: float) -> int:
    """``command_to_int16`` of a finite float."""
    return int(round(unit_clip(v) * SCALE))


def int16_to_command(raw: int) -> float:
    v = raw / SCALE
    return v if v > -1.0 else -1.0


def encode_command(seq: int, commands: Sequence[float], armed: bool) -> bytes:
    """COMMAND: uint8 count, count x int16 (LE) scaled from -1..1, uint8 flags (bit 0 armed).

    Values are sent as given (clipped, non-finite zeroed) whatever ``armed`` says: zeroing when
    disarmed is the sender's policy (:class:`SerialOutput`); the board zeroes them as well.
    """
    return command_frame(seq, [command_to_int16(c) for c in commands], armed)


def command_frame(seq: int, raw: list[int], armed: bool) -> bytes:
    """``encode_command`` of values already scaled (``finite_to_int16``): the header, the
    payload and the CRC packed by one struct for the count (the frame is sent every tick)."""
    n = len(raw)
    if n > MAX_COMMAND_THRUSTERS:
        raise ValueError(f"{n} thrusters exceed the {MAX_COMMAND_THRUSTERS} a COMMAND holds")
    layout = _COMMAND_FRAMES.get(n)
    if layout is None:
        layout = _COMMAND_FRAMES[n] = struct.Struct(f"<BBBBB{n}hB")
    frame = layout.pack(START, 2 + 2 * n, seq & 0xFF, MSG_COMMAND, n, *raw,
                        CMD_FLAG_ARMED if armed else 0)
    return frame + _CRC_LE.pack(crc16_ccitt_false(frame[1:]))


class ThrusterStatus(NamedTuple):
    """One thruster's part of a STATUS (a NamedTuple: immutable and compared by value as a
    frozen dataclass is, built in a third of the time, six at every STATUS both ends)."""

    rpm: int = 0                 # int16, signed (reverse < 0)
    voltage_mV: int = 0          # uint16
    current_mA: int = 0          # uint16
    temperature_C: int = 0       # int8
    faults: int = 0              # uint8, FAULT_* bits


_STATUS_LIMITS: Final = ((-32768, 32767), (0, 65535), (0, 65535), (-128, 127), (0, 255))
_STATUS_LAYOUTS: Final[dict[int, struct.Struct]] = {}  # thruster count -> STATUS payload struct


def encode_status(seq: int, thrusters: Sequence[tuple], flags: int = 0) -> bytes:
    """STATUS: uint8 count, count x (int16 rpm, uint16 mV, uint16 mA, int8 degC, uint8 faults),
    uint8 board flags (bit 0 watchdog tripped). ``thrusters``: ThrusterStatus, or their fields
    as plain tuples. Out-of-range fields are saturated."""
    n = len(thrusters)
    if n > MAX_STATUS_THRUSTERS:
        raise ValueError(f"{n} thrusters exceed the {MAX_STATUS_THRUSTERS} a STATUS holds")
    layout = _STATUS_LAYOUTS.get(n)
    if layout is None:
        layout = _STATUS_LAYOUTS[n] = struct.Struct("<B" + "hHHbB" * n + "B")
    fields = [v for t in thrusters for v in t]
    try:                                   # the usual case: integers in range, packed at once
        payload = layout.pack(n, *fields, flags & 0xFF)
    except struct.error:                   # a float, or out of range: saturated field by field
        payload = layout.pack(n, *[min(hi, max(lo, int(v))) for v, (lo, hi) in
                                   zip(fields, _STATUS_LIMITS * n)], flags & 0xFF)
    return encode_frame(seq, MSG_STATUS, payload)


def encode_ack(seq: int, acked_seq: int, acked_type: int) -> bytes:
    return encode_frame(seq, MSG_ACK, bytes((acked_seq & 0xFF, acked_type & 0xFF)))


def encode_nack(seq: int, acked_seq: int, acked_type: int, reason: int) -> bytes:
    return encode_frame(seq, MSG_NACK,
                        bytes((acked_seq & 0xFF, acked_type & 0xFF, reason & 0xFF)))


# The frames are NamedTuples, immutable as frozen dataclasses are; a compiled frozen dataclass
# still runs an interpreted __init__ (4.6 k instructions a COMMAND, one every lockstep tick).
class CommandFrame(NamedTuple):
    seq: int
    commands: tuple          # floats, -1..1
    flags: int

    @property
    def armed(self) -> bool:
        return bool(self.flags & CMD_FLAG_ARMED)


class StatusFrame(NamedTuple):
    seq: int
    thrusters: tuple         # ThrusterStatus
    flags: int

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & BOARD_FLAG_WATCHDOG)


class AckFrame(NamedTuple):
    seq: int
    acked_seq: int
    acked_type: int


class NackFrame(NamedTuple):
    seq: int
    acked_seq: int
    acked_type: int
    reason: int


Frame = Union[CommandFrame, StatusFrame, AckFrame, NackFrame]

# A NamedTuple's constructor and ``_make`` are interpreted Python (~2k instructions each; a
# STATUS has seven), both ending in ``tuple.__new__(cls, values)``: the decoder, which has
# exactly the fields, calls that.
new_tuple: Final = tuple.__new__


def _length_ok(msg_type: int, length: int) -> bool:
    """Whether ``length`` can be a payload length of ``msg_type`` (before the count is read)."""
    if msg_type == MSG_COMMAND:
        return length >= 2 and length % 2 == 0
    if msg_type == MSG_STATUS:
        return length >= 2 and (length - 2) % _THRUSTER_STATUS.size == 0
    if msg_type == MSG_ACK:
        return length == 2
    if msg_type == MSG_NACK:
        return length == 3
    return False                                  # unknown type: not a frame


def _count_ok(msg_type: int, length: int, count: int) -> bool:
    if msg_type == MSG_COMMAND:
        return length == 2 + 2 * count
    if msg_type == MSG_STATUS:
        return length == 2 + _THRUSTER_STATUS.size * count
    return True


def _command_layout(n: int) -> struct.Struct:
    """COMMAND's payload for ``n`` thrusters: count, n x int16, flags."""
    layout = _COMMAND_LAYOUTS.get(n)
    if layout is None:
        layout = _COMMAND_LAYOUTS[n] = struct.Struct(f"<B{n}hB")
    return layout


def _decode(seq: int, msg_type: int, payload: bytes) -> Frame:
    if msg_type == MSG_COMMAND:
        # typed: compiled, the items are read from the tuple, not through Python's indexing
        values: tuple[int, ...] = _command_layout(payload[0]).unpack(payload)
        commands = tuple([int16_to_command(values[i]) for i in range(1, len(values) - 1)])
        return new_tuple(CommandFrame, (seq, commands, values[-1]))
    if msg_type == MSG_STATUS:
        n = payload[0]
        thrusters = tuple([new_tuple(ThrusterStatus, t) for t in
                           _THRUSTER_STATUS.iter_unpack(payload[1:1 + _THRUSTER_STATUS.size * n])])
        return new_tuple(StatusFrame, (seq, thrusters, payload[-1]))
    if msg_type == MSG_ACK:
        return AckFrame(seq, payload[0], payload[1])
    return NackFrame(seq, payload[0], payload[1], payload[2])


def _single_frame(data: bytes) -> bool:
    """Whether ``data`` is one whole frame with a good CRC and nothing else (what
    ``FrameParser._valid_at(0)`` finds when the frame is all the buffer holds)."""
    n = len(data)
    if n < HEADER_LEN + 1 + CRC_LEN or data[0] != START:
        return False
    length, msg_type = data[1], data[3]
    if n != HEADER_LEN + length + CRC_LEN or not _length_ok(msg_type, length) \
            or not _count_ok(msg_type, length, data[HEADER_LEN]):
        return False
    return crc16_ccitt_false(data[1:n - CRC_LEN]) == data[n - 2] | data[n - 1] << 8


class FrameParser:
    """Streaming decoder: ``feed(bytes) -> [frames]``; resynchronises, counts, never raises.

    After a start byte the header must be plausible (a known type, a length that type can have,
    then a count that matches the length) before the parser waits for the rest of the frame, so
    a stray 0xA5 in line noise is dropped at once. A candidate that fails its CRC is dropped one
    byte at a time and the search resumes inside it. A candidate still incomplete, or failing its
    CRC, that contains a complete valid frame further on is a truncated frame: it is dropped and
    the later frame decoded (a lost tail never holds up the frames behind it).

    Counters: ``frames`` (decoded), ``crc_errors``, ``truncated``, ``skipped_bytes`` (bytes
    discarded outside any frame, including stray start bytes); ``bad_frames`` is
    ``crc_errors + truncated``.
    """

    def __init__(self):
        self._buf = bytearray()
        self.frames = 0
        self.crc_errors = 0
        self.truncated = 0
        self.skipped_bytes = 0

    @property
    def bad_frames(self) -> int:
        return self.crc_errors + self.truncated

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def feed(self, data) -> list:
        out: list = []
        if not self._buf and data.__class__ is bytes and _single_frame(data):
            # the usual read, one whole frame: decoded from the bytes, with no buffer kept
            out.append(_decode(data[2], data[3], data[HEADER_LEN:len(data) - CRC_LEN]))
            self.frames += 1
            return out
        try:
            self._buf += bytes(data)
        except (TypeError, ValueError):
            return out
        try:
            self._drain(out)
        except Exception:          # defensive: a parser bug must not take the control loop down
            self.skipped_bytes += len(self._buf)
            self._buf.clear()
        return out

    # ------------------------------------------------------------------ internals

    def _check(self, k: int) -> int:
        """At a start byte at ``k``: ``BAD``, ``MORE`` (the header is not all there yet) or the
        total frame length."""
        buf = self._buf
        avail = len(buf) - k
        if avail < HEADER_LEN:
            return MORE
        length, msg_type = buf[k + 1], buf[k + 3]
        if not _length_ok(msg_type, length):
            return BAD
        if avail < HEADER_LEN + 1:
            return MORE
        if not _count_ok(msg_type, length, buf[k + HEADER_LEN]):
            return BAD
        return HEADER_LEN + length + CRC_LEN

    def _valid_at(self, k: int) -> int:
        """The total length of a complete frame with a good CRC at ``k``, else 0."""
        total = self._check(k)
        buf = self._buf
        if total <= 0 or len(buf) - k < total:
            return 0
        crc = buf[k + total - 2] | (buf[k + total - 1] << 8)
        return total if crc16_ccitt_false(buf[k + 1:k + total - 2]) == crc else 0

    def _later_frame(self, start: int, end: int):
        """The first position in [start, end) where a complete valid frame starts."""
        k = self._buf.find(START, start, end)
        while k >= 0:
            if self._valid_at(k):
                return k
            k = self._buf.find(START, k + 1, end)
        return None

    def _drain(self, out: list) -> None:
        buf = self._buf
        while buf:
            total = self._valid_at(0) if buf[0] == START else 0
            if total:                                        # the usual case: a whole frame
                out.append(_decode(buf[2], buf[3], bytes(buf[HEADER_LEN:total - CRC_LEN])))
                del buf[:total]
                self.frames += 1
                continue
            k = buf.find(START)
            if k < 0:
                self.skipped_bytes += len(buf)
                buf.clear()
                return
            if k:
                self.skipped_bytes += k
                del buf[:k]
                continue
            total = self._check(0)
            if total == BAD:
                self.skipped_bytes += 1
                del buf[:1]
                continue
            if total == MORE or len(buf) < total:
                later = self._later_frame(1, len(buf))
                if later is None:
                    return                                   # wait for more bytes
                self.truncated += 1
                del buf[:later]
                continue
            later = self._later_frame(1, total)              # whole, and its CRC failed
            if later is not None:
                self.truncated += 1
                del buf[:later]
            else:
                self.crc_errors += 1
                del buf[:1]
