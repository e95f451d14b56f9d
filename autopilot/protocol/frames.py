"""Whole MAVLink 2 frames decoded the way pymavlink's parser decodes them, without its
byte-by-byte state machine: the lockstep link's hot path (a tick's bundle is a few complete,
unsigned frames; pymavlink's ``parse_char`` / ``decode`` cost ~10 us a message in Python).

``decode_frames(mav, data)`` decodes the leading run of frames it can vouch for (protocol 2,
no incompatibility flag, known message id, good CRC, nothing buffered in ``mav``, no signing,
no callback) into the same message objects pymavlink builds (fields, ``_header``, ``_msgbuf``,
``_payload``, ``_crc``) and keeps ``mav``'s receive counters as ``parse_char`` would; it returns
them with the offset where it stopped. The caller hands the rest to pymavlink, which then sees
exactly the bytes it would have seen at that frame boundary; ``parse(mav, data)`` is the two
together, with the bytes that did not parse counted. ``encode(mav, msgtype, *values)``
is the other direction: the bytes ``msgtype(*values).pack(mav)`` gives, without building the
message object.
"""
from __future__ import annotations

import re
import struct
from typing import Final

from autopilot.protocol.mavlink_dialect import mavlink

_HEADER: Final = 10   # MAVLink 2 header: magic, len, incompat, compat, seq, sys, comp, id (3)
_CRC: Final = 2
_MARKER_V2: Final = 253       # mavlink.PROTOCOL_MARKER_V2
assert _MARKER_V2 == mavlink.PROTOCOL_MARKER_V2
_crc16: Final = mavlink.mcrf4xx
_KNOWN: Final = mavlink.mavlink_map    # message id -> class
_plans: Final[dict] = {}


def _codes(fmt: str) -> list[str]:
    """One struct code per unpacked item ('10s' is one bytes item, '4f' four floats)."""
    out = []
    for count, code in re.findall(r"(\d*)([a-zA-Z?])", fmt):
        out.extend([code] if code == "s" else [code] * int(count or 1))
    return out


def _plan(msgtype) -> tuple:
    """Per message class: (struct, CRC extra byte, how pymavlink's decode maps the unpacked
    wire-order items to the constructor's values: None when they are the values as they are,
    else one (wire index, length, text) per field in the constructor's order: an array becomes
    a list, a string loses its trailing NULs (``_values``))."""
    codes = _codes(msgtype.unpacker.format)
    lengths = msgtype.lengths
    if (list(msgtype.orders) == list(range(len(lengths))) and set(lengths) <= {1}
            and not {"s", "c"} & set(codes)):
        return msgtype.unpacker, bytes((msgtype.crc_extra,)), None
    fields = []
    for order in msgtype.orders:
        tip = sum(lengths[:order])
        fields.append((tip, lengths[order], codes[tip] in ("s", "c")))
    return msgtype.unpacker, bytes((msgtype.crc_extra,)), tuple(fields)


def _values(t: tuple, fields: tuple[tuple[int, int, bool], ...]) -> list:
    out: list = []
    for tip, length, text in fields:
        if text:
            out.append(t[tip].rstrip(b"\x00"))
        elif length == 1:
            out.append(t[tip])
        else:
            out.append(list(t[tip:tip + length]))
    return out


def _plan_of(msgtype) -> tuple:
    plan = _plans.get(msgtype)
    if plan is None:
        plan = _plans[msgtype] = _plan(msgtype)
    return plan


def _wire_values(msgtype, frame: bytes | bytearray, mlen: int) -> tuple:
    """The frame's payload unpacked, in wire order (arrays flattened); MAVLink 2 strips the
    payload's trailing zeros, put back here."""
    unpacker = _plan_of(msgtype)[0]
    size = unpacker.size
    if mlen >= size:
        return unpacker.unpack_from(frame, _HEADER)
    return unpacker.unpack(frame[_HEADER:_HEADER + mlen] + bytes(size - mlen))


def _message(msgtype, msgbuf: bytearray, mlen: int):
    fields = _plan_of(msgtype)[2]
    t = _wire_values(msgtype, msgbuf, mlen)
    m = msgtype(*t) if fields is None else msgtype(*_values(t, fields))
    m._msgbuf = msgbuf
    m._payload = msgbuf[6:-_CRC]                # pymavlink's slice, as it is
    m._crc = msgbuf[-2] | msgbuf[-1] << 8
    h = m._header      # the constructor's MAVLink_header(id, incompat_flags 0, as on the fast
                       # path): the rest from the wire
    h.mlen = mlen
    h.seq = msgbuf[4]
    h.srcSystem = msgbuf[5]
    h.srcComponent = msgbuf[6]
    h.compat_flags = msgbuf[3]
    return m


def decode_frames(mav: mavlink.MAVLink, data: bytes, light: dict | None = None
                  ) -> tuple[list, int]:
    """(messages, offset): the frames at the start of ``data`` decoded, and where the bytes
    the fast path does not take begin (0: hand all of them to pymavlink). ``light``: message
    class -> a maker of its fields from their wire-order values, for the messages a caller
    wants without pymavlink's object (the lockstep links' tick messages: sitl_link.py)."""
    if (mav.buf_index != len(mav.buf) or mav.signing.secret_key is not None
            or mav.callback is not None or _crc16 is None):
        return [], 0
    out = []
    off = 0
    end = len(data)
    while off + _HEADER + _CRC <= end and data[off] == _MARKER_V2 and data[off + 2] == 0:
        mlen = data[off + 1]
        stop = off + _HEADER + mlen + _CRC
        msgtype = _KNOWN.get(data[off + 7] | data[off + 8] << 8 | data[off + 9] << 16)
        if stop > end or msgtype is None:
            break
        crc = data[stop - 2] | data[stop - 1] << 8
        if _crc16(bytes(data[off + 1:stop - 2]) + _plan_of(msgtype)[1], 0xFFFF) != crc:
            break
        make = light.get(msgtype) if light is not None else None
        try:
            m = (_message(msgtype, bytearray(data[off:stop]), mlen) if make is None
                 else make(_wire_values(msgtype, data[off:stop], mlen)))
        except Exception:                       # pymavlink will say what is wrong with it
            break
        out.append(m)
        off = stop
    if out:
        mav.total_bytes_received += off
        mav.total_packets_received += len(out)
        mav.expected_length = _HEADER + _CRC
    return out, off


def parse(mav: mavlink.MAVLink, data: bytes, light: dict | None = None) -> tuple[list, int]:
    """The good messages in ``data`` and the number of bytes that did not parse. Whole clean
    frames take the fast path (``decode_frames``, with its ``light`` makers), the rest
    pymavlink's parser. Compiled here with the decode (``autopilot.protocol.transport``
    re-exports it)."""
    good, off = decode_frames(mav, data, light)
    if off == len(data):
        return good, 0
    msgs = mav.parse_buffer(data[off:] if off else data) or []
    good += [m for m in msgs if m.get_type() != "BAD_DATA"]
    bad = sum(len(m.get_msgbuf()) for m in msgs if m.get_type() == "BAD_DATA")
    return good, bad


def _wire_plan(msgtype) -> tuple:
    """(None when ``msgtype``'s constructor values already are the wire items (no arrays, the
    same order), else one (value index, array length or 0) per wire field (``_spread``); its
    struct, id and CRC extra byte), read off the class once: a class attribute costs a walk of
    its MRO at every read."""
    names = msgtype.fieldnames
    order = tuple((names.index(name), length) for name, length
                  in zip(msgtype.ordered_fieldnames, msgtype.array_lengths))
    same = all(not length and i == k for k, (i, length) in enumerate(order))
    return (None if same else order), msgtype.unpacker, msgtype.id, bytes((msgtype.crc_extra,))


def _spread(values: tuple, order: tuple[tuple[int, int], ...]) -> list:
    out: list = []
    for i, length in order:
        if length:
            out.extend(values[i][:length])
        else:
            out.append(values[i])
    return out


_wire: Final[dict] = {}
_frame_header: Final = struct.Struct("<BBBBBBBHB")


def encode(mav: mavlink.MAVLink, msgtype, *values) -> bytes:
    """``msgtype(*values).pack(mav)`` without building the message: the same bytes (payload's
    trailing zeros stripped, header with ``mav``'s seq and ids, CRC with the CRC extra). For
    messages of numbers and number arrays (no strings); a signing ``mav`` takes pymavlink's
    path."""
    if mav.signing.sign_outgoing or _crc16 is None:
        return msgtype(*values).pack(mav)
    order, unpacker, msg_id, crc_extra = _wire_of(msgtype)
    return _framed(mav, msg_id, crc_extra,
                   unpacker.pack(*(values if order is None else _spread(values, order))))


def encode_payload(mav: mavlink.MAVLink, msgtype, payload: bytes) -> bytes:
    """The frame ``encode`` makes of ``msgtype``'s wire ``payload`` (all its fields packed, in
    wire order), for a caller that packs its own: the lockstep echo keeps its 16 NaN controls
    packed (sitl_link.encode_actuators). Unsigned: a signing ``mav`` wants ``encode``."""
    _, _, msg_id, crc_extra = _wire_of(msgtype)
    return _framed(mav, msg_id, crc_extra, payload)


def _wire_of(msgtype) -> tuple:
    plan = _wire.get(msgtype)
    if plan is None:
        plan = _wire[msgtype] = _wire_plan(msgtype)
    return plan


def _framed(mav: mavlink.MAVLink, msg_id: int, crc_extra: bytes, payload: bytes) -> bytes:
    payload = payload.rstrip(b"\x00") or payload[:1]
    frame = _frame_header.pack(_MARKER_V2, len(payload), 0, 0, mav.seq, mav.srcSystem,
                               mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16) + payload
    crc = (_crc16(frame[1:] + crc_extra, 0xFFFF) if _crc16 is not None
           else mavlink.x25crc(frame[1:] + crc_extra).crc)
    return frame + bytes((crc & 0xFF, crc >> 8))


_numeric: Final[dict] = {}    # message class -> its field names if all are numbers, else None


def _number_fields(msgtype) -> tuple | None:
    if {"s", "c"} & set(_codes(msgtype.unpacker.format)):
        return None
    return tuple(msgtype.fieldnames)


def pack_message(mav: mavlink.MAVLink, msg) -> bytes:
    """``msg.pack(mav)``'s bytes, through ``encode`` when its fields are all numbers (the
    telemetry: pymavlink's interpreted ``pack`` costs ~8 us a message, ``encode`` ~3); a
    message with a string field (STATUSTEXT, PARAM_VALUE) is packed by pymavlink. Leaves
    ``msg`` as it was (pymavlink's ``pack`` also keeps the bytes in it: nobody reads them on
    the way out)."""
    msgtype = type(msg)
    if msgtype in _numeric:
        names = _numeric[msgtype]
    else:
        names = _numeric[msgtype] = _number_fields(msgtype)
    if names is None or mav.signing.sign_outgoing:
        return msg.pack(mav)
    return encode(mav, msgtype, *[getattr(msg, name) for name in names])
