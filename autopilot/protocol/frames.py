"""Whole MAVLink 2 frames decoded the way pymavlink's parser decodes them, without its
byte-by-byte state machine: the lockstep link's hot path (a tick's bundle is a few complete,
unsigned frames; pymavlink's ``parse_char`` / ``decode`` cost ~10 us a message in Python).

``decode_frames(mav, data)`` decodes the leading run of frames it can vouch for (protocol 2,
no incompatibility flag, known message id, good CRC, nothing buffered in ``mav``, no signing,
no callback) into the same message objects pymavlink builds (fields, ``_header``, ``_msgbuf``,
``_payload``, ``_crc``) and keeps ``mav``'s receive counters as ``parse_char`` would; it returns
them with the offset where it stopped. The caller hands the rest to pymavlink, which then sees
exactly the bytes it would have seen at that frame boundary. ``encode(mav, msgtype, *values)``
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
_Header: Final = mavlink.MAVLink_header
_crc16: Final = mavlink.mcrf4xx
_plans: Final[dict] = {}


def _codes(fmt: str) -> list[str]:
    """One struct code per unpacked item ('10s' is one bytes item, '4f' four floats)."""
    out = []
    for count, code in re.findall(r"(\d*)([a-zA-Z?])", fmt):
        out.extend([code] if code == "s" else [code] * int(count or 1))
    return out


def _plan(msgtype) -> tuple:
    """Per message class: (struct, CRC extra byte, the constructor's values from the unpacked
    wire-order items ``t``), as pymavlink's decode maps them: fields reordered, arrays as lists,
    strings stripped of their trailing NULs. The mapping is compiled to one expression (as
    ``collections.namedtuple`` does): a loop over the fields costs more than the decode."""
    codes = _codes(msgtype.unpacker.format)
    lengths = msgtype.lengths
    terms = []
    for order in msgtype.orders:
        tip = sum(lengths[:order])
        if codes[tip] in ("s", "c"):
            terms.append(f"t[{tip}].rstrip(NUL)")
        elif lengths[order] == 1:
            terms.append(f"t[{tip}]")
        else:
            terms.append(f"list(t[{tip}:{tip + lengths[order]}])")
    values = eval(f"lambda t: ({', '.join(terms)},)", {"NUL": b"\x00"})
    return msgtype.unpacker, bytes((msgtype.crc_extra,)), values


def _plan_of(msgtype) -> tuple:
    plan = _plans.get(msgtype)
    if plan is None:
        plan = _plans[msgtype] = _plan(msgtype)
    return plan


def _message(msgtype, msgbuf: bytearray, mlen: int):
    unpacker, _, values = _plan_of(msgtype)
    size = unpacker.size
    if mlen >= size:
        t = unpacker.unpack_from(msgbuf, _HEADER)
    else:                                       # MAVLink 2 strips trailing zeros
        t = unpacker.unpack(msgbuf[_HEADER:_HEADER + mlen] + bytes(size - mlen))
    m = msgtype(*values(t))
    m._signed = False
    m._msgbuf = msgbuf
    m._payload = msgbuf[6:-_CRC]                # pymavlink's slice, as it is
    m._crc = msgbuf[-2] | msgbuf[-1] << 8
    m._header = _Header(msgbuf[7] | msgbuf[8] << 8 | msgbuf[9] << 16, 0,
                                       msgbuf[3], mlen, msgbuf[4], msgbuf[5], msgbuf[6])
    return m


def decode_frames(mav: mavlink.MAVLink, data: bytes) -> tuple[list, int]:
    """(messages, offset): the frames at the start of ``data`` decoded, and where the bytes
    the fast path does not take begin (0: hand all of them to pymavlink)."""
    if (mav.buf_index != len(mav.buf) or mav.signing.secret_key is not None
            or mav.callback is not None or _crc16 is None):
        return [], 0
    out = []
    off = 0
    end = len(data)
    known = mavlink.mavlink_map
    while off + _HEADER + _CRC <= end and data[off] == _MARKER_V2 and data[off + 2] == 0:
        mlen = data[off + 1]
        stop = off + _HEADER + mlen + _CRC
        msgtype = known.get(data[off + 7] | data[off + 8] << 8 | data[off + 9] << 16)
        if stop > end or msgtype is None:
            break
        crc = data[stop - 2] | data[stop - 1] << 8
        if _crc16(bytes(data[off + 1:stop - 2]) + _plan_of(msgtype)[1], 0xFFFF) != crc:
            break
        try:
            m = _message(msgtype, bytearray(data[off:stop]), mlen)
        except Exception:                       # pymavlink will say what is wrong with it
            break
        out.append(m)
        off = stop
    if out:
        mav.total_bytes_received += off
        mav.total_packets_received += len(out)
        mav.expected_length = _HEADER + _CRC
    return out, off


def _wire_plan(msgtype) -> tuple:
    """(``values -> wire-order items`` for ``msgtype``'s constructor values (arrays spread,
    fields in wire order) compiled to one expression as the decode's, None when the values
    already are the wire items (no arrays, the same order); its struct, id and CRC extra byte),
    read off the class once: a class attribute costs a walk of its MRO at every read."""
    names = msgtype.fieldnames
    terms = []
    same = True
    for k, (name, length) in enumerate(zip(msgtype.ordered_fieldnames, msgtype.array_lengths)):
        i = names.index(name)
        terms.append(f"*v[{i}][:{length}]" if length else f"v[{i}]")
        same = same and not length and i == k
    order = None if same else eval(f"lambda v: ({', '.join(terms)},)")
    return order, msgtype.unpacker, msgtype.id, bytes((msgtype.crc_extra,))


_wire: Final[dict] = {}
_frame_header: Final = struct.Struct("<BBBBBBBHB")


def encode(mav: mavlink.MAVLink, msgtype, *values) -> bytes:
    """``msgtype(*values).pack(mav)`` without building the message: the same bytes (payload's
    trailing zeros stripped, header with ``mav``'s seq and ids, CRC with the CRC extra). For
    messages of numbers and number arrays (no strings); a signing ``mav`` takes pymavlink's
    path."""
    if mav.signing.sign_outgoing or _crc16 is None:
        return msgtype(*values).pack(mav)
    if msgtype in _wire:
        order, unpacker, msg_id, crc_extra = _wire[msgtype]
    else:
        order, unpacker, msg_id, crc_extra = _wire[msgtype] = _wire_plan(msgtype)
    payload = unpacker.pack(*(values if order is None else order(values)))
    payload = payload.rstrip(b"\x00") or payload[:1]
    frame = _frame_header.pack(_MARKER_V2, len(payload), 0, 0, mav.seq, mav.srcSystem,
                               mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16) + payload
    crc = _crc16(frame[1:] + crc_extra, 0xFFFF)
    return frame + bytes((crc & 0xFF, crc >> 8))
