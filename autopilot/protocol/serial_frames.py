"""The thruster board's framed protocol (docs/serial_protocol.md), both directions: the
autopilot's COMMAND and the board's STATUS, ACK and NACK.

The vehicle pairs a Raspberry Pi (the autopilot) with an MK66 microcontroller driving the ESCs.
Frame: ``A5 | LEN | SEQ | TYPE | PAYLOAD[LEN] | CRC16 (LE)``, the CRC being CRC-16/CCITT-FALSE
over LEN..PAYLOAD. Pure encoders and a never-raising streaming parser; the driver over a port
is autopilot/outputs/serial_link.py, the board stand-in sitl/thruster_board.py.
"""
from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass
from typing import NamedTuple, Sequence, Union

START = 0xA5
HEADER_LEN = 4            # start, length, sequence, type
CRC_LEN = 2
MAX_PAYLOAD = 255
MAX_FRAME = HEADER_LEN + MAX_PAYLOAD + CRC_LEN

MSG_COMMAND = 0x01        # autopilot -> board
MSG_STATUS = 0x02         # board -> autopilot
MSG_ACK = 0x03            # either way, optional
MSG_NACK = 0x04           # either way, optional

CMD_FLAG_ARMED = 0x01     # COMMAND flags bit 0
BOARD_FLAG_WATCHDOG = 0x01  # STATUS board flags bit 0: the 250 ms command watchdog tripped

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

SCALE = 32767
WATCHDOG_S = 0.25         # the board zeroes its thrusters after this long without a COMMAND

_THRUSTER_STATUS = struct.Struct("<hHHbB")   # rpm, voltage_mV, current_mA, temperature_C, faults
_CRC_LE = struct.Struct("<H")
_COMMAND_LAYOUTS: dict[int, struct.Struct] = {}   # thruster count -> COMMAND payload struct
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
    body = bytes((len(payload), seq & 0xFF, msg_type & 0xFF)) + bytes(payload)
    return bytes((START,)) + body + _CRC_LE.pack(crc16_ccitt_false(body))


def command_to_int16(value: float) -> int:
    """-1..1 -> -32767..32767; out of range clipped, non-finite (NaN, +-inf) zeroed."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return 0
    if not math.isfinite(v):
        return 0
    return int(round(min(1.0, max(-1.0, v)) * SCALE))


def int16_to_command(raw: int) -> float:
    return max(-1.0, raw / SCALE)


def encode_command(seq: int, commands: Sequence[float], armed: bool) -> bytes:
    """COMMAND: uint8 count, count x int16 (LE) scaled from -1..1, uint8 flags (bit 0 armed).

    Values are sent as given (clipped, non-finite zeroed) whatever ``armed`` says: zeroing when
    disarmed is the sender's policy (:class:`SerialOutput`); the board zeroes them as well.
    """
    n = len(commands)
    if n > MAX_COMMAND_THRUSTERS:
        raise ValueError(f"{n} thrusters exceed the {MAX_COMMAND_THRUSTERS} a COMMAND holds")
    layout = _COMMAND_LAYOUTS.get(n)
    if layout is None:
        layout = _COMMAND_LAYOUTS[n] = struct.Struct(f"<B{n}hB")
    payload = layout.pack(n, *[command_to_int16(c) for c in commands],
                          CMD_FLAG_ARMED if armed else 0)
    return encode_frame(seq, MSG_COMMAND, payload)


class ThrusterStatus(NamedTuple):
    """One thruster's part of a STATUS (a NamedTuple: immutable and compared by value as a
    frozen dataclass is, built in a third of the time, six at every STATUS both ends)."""

    rpm: int = 0                 # int16, signed (reverse < 0)
    voltage_mV: int = 0          # uint16
    current_mA: int = 0          # uint16
    temperature_C: int = 0       # int8
    faults: int = 0              # uint8, FAULT_* bits


def encode_status(seq: int, thrusters: Sequence[ThrusterStatus], flags: int = 0) -> bytes:
    """STATUS: uint8 count, count x (int16 rpm, uint16 mV, uint16 mA, int8 degC, uint8 faults),
    uint8 board flags (bit 0 watchdog tripped). Out-of-range fields are saturated."""
    n = len(thrusters)
    if n > MAX_STATUS_THRUSTERS:
        raise ValueError(f"{n} thrusters exceed the {MAX_STATUS_THRUSTERS} a STATUS holds")

    def sat(v, lo, hi):
        return int(min(hi, max(lo, int(v))))

    parts = [bytes((n,))]
    for t in thrusters:
        parts.append(_THRUSTER_STATUS.pack(sat(t.rpm, -32768, 32767),
                                           sat(t.voltage_mV, 0, 65535),
                                           sat(t.current_mA, 0, 65535),
                                           sat(t.temperature_C, -128, 127),
                                           sat(t.faults, 0, 255)))
    parts.append(bytes((flags & 0xFF,)))
    return encode_frame(seq, MSG_STATUS, b"".join(parts))


def encode_ack(seq: int, acked_seq: int, acked_type: int) -> bytes:
    return encode_frame(seq, MSG_ACK, bytes((acked_seq & 0xFF, acked_type & 0xFF)))


def encode_nack(seq: int, acked_seq: int, acked_type: int, reason: int) -> bytes:
    return encode_frame(seq, MSG_NACK,
                        bytes((acked_seq & 0xFF, acked_type & 0xFF, reason & 0xFF)))


@dataclass(frozen=True)
class CommandFrame:
    seq: int
    commands: tuple          # floats, -1..1
    flags: int

    @property
    def armed(self) -> bool:
        return bool(self.flags & CMD_FLAG_ARMED)


@dataclass(frozen=True)
class StatusFrame:
    seq: int
    thrusters: tuple         # ThrusterStatus
    flags: int

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & BOARD_FLAG_WATCHDOG)


@dataclass(frozen=True)
class AckFrame:
    seq: int
    acked_seq: int
    acked_type: int


@dataclass(frozen=True)
class NackFrame:
    seq: int
    acked_seq: int
    acked_type: int
    reason: int


Frame = Union[CommandFrame, StatusFrame, AckFrame, NackFrame]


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


def _decode(seq: int, msg_type: int, payload: bytes) -> Frame:
    if msg_type == MSG_COMMAND:
        n = payload[0]
        raw = struct.unpack_from(f"<{n}h", payload, 1)
        return CommandFrame(seq, tuple(int16_to_command(r) for r in raw), payload[1 + 2 * n])
    if msg_type == MSG_STATUS:
        n = payload[0]
        size = _THRUSTER_STATUS.size
        thrusters = tuple(ThrusterStatus(*_THRUSTER_STATUS.unpack_from(payload, 1 + i * size))
                          for i in range(n))
        return StatusFrame(seq, thrusters, payload[1 + size * n])
    if msg_type == MSG_ACK:
        return AckFrame(seq, payload[0], payload[1])
    return NackFrame(seq, payload[0], payload[1], payload[2])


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

    def _check(self, k: int):
        """At a start byte at ``k``: 'bad', 'more', or the total frame length."""
        buf = self._buf
        avail = len(buf) - k
        if avail < HEADER_LEN:
            return "more"
        length, msg_type = buf[k + 1], buf[k + 3]
        if not _length_ok(msg_type, length):
            return "bad"
        if avail < HEADER_LEN + 1:
            return "more"
        if not _count_ok(msg_type, length, buf[k + HEADER_LEN]):
            return "bad"
        return HEADER_LEN + length + CRC_LEN

    def _valid_at(self, k: int):
        """The total length of a complete frame with a good CRC at ``k``, else None."""
        total = self._check(k)
        if not isinstance(total, int) or len(self._buf) - k < total:
            return None
        buf = self._buf
        crc = buf[k + total - 2] | (buf[k + total - 1] << 8)
        if crc16_ccitt_false(memoryview(buf)[k + 1:k + total - 2]) != crc:
            return None
        return total

    def _later_frame(self, start: int, end: int):
        """The first position in [start, end) where a complete valid frame starts."""
        k = self._buf.find(START, start, end)
        while k >= 0:
            if self._valid_at(k) is not None:
                return k
            k = self._buf.find(START, k + 1, end)
        return None

    def _drain(self, out: list) -> None:
        buf = self._buf
        while buf:
            k = buf.find(START)
            if k < 0:
                self.skipped_bytes += len(buf)
                buf.clear()
                return
            if k:
                self.skipped_bytes += k
                del buf[:k]
            total = self._check(0)
            if total == "bad":
                self.skipped_bytes += 1
                del buf[:1]
                continue
            if total == "more" or len(buf) < total:
                later = self._later_frame(1, len(buf))
                if later is None:
                    return                                   # wait for more bytes
                self.truncated += 1
                del buf[:later]
                continue
            if self._valid_at(0) is not None:
                frame = _decode(buf[2], buf[3], bytes(buf[HEADER_LEN:total - CRC_LEN]))
                del buf[:total]
                self.frames += 1
                out.append(frame)
                continue
            later = self._later_frame(1, total)
            if later is not None:
                self.truncated += 1
                del buf[:later]
            else:
                self.crc_errors += 1
                del buf[:1]
