"""DroneCAN codec on python-can frames: a fast path for the hot messages, ``dronecan`` for the rest.

RawCommand, esc.Status and NodeStatus are encoded by ``dronecan_fast`` (hand-packed, checked bit
for bit against ``dronecan``); ``reference_frames`` builds any message with the ``dronecan``
package, whose ``Transfer`` does the DSDL (de)serialisation, the multi-frame split with the
transfer CRC, the tail byte (start/end of transfer, toggle bit, 5-bit transfer id) and the CRC
check on reassembly. ``Reassembler(fast=True)`` decodes the three hot messages with
``dronecan_fast`` (payloads as its NamedTuples, same field names) and everything else with
``dronecan``; ``fast=False`` (the monitor, the reference in tests) decodes all with ``dronecan``.

The bus stays in python-can's hands: dronecan 1.0.27's own python-can driver
(``dronecan.driver``, ``dronecan.make_node``) mis-handles ``flush_tx_buffer`` and takes its
timeout in milliseconds, so it is not used; nor is its ``TransferManager``, whose
``remove_inactive_transfers`` deletes from a dict while iterating it.

Messages used (uavcan.* standard DSDL, as ArduPilot's AP_DroneCAN sends and reads them):

- ``uavcan.equipment.esc.RawCommand`` (1030): ``saturated int14[<=20] cmd``, -8191..8191, the
  array index is the ESC index; the last field, so tail-array optimised: 4 ESCs fit one frame
  (56 bits), 5 or more need a multi-frame transfer.
- ``uavcan.equipment.esc.Status`` (1034): error_count, voltage, current, temperature (kelvin),
  rpm, power_rating_pct, esc_index.
- ``uavcan.protocol.NodeStatus`` (341): uptime_sec, health, mode, sub_mode, vendor code.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final, Iterable, Iterator, NamedTuple, Sequence

import can

# MAVLink 2 before dronecan: dronecan imports pymavlink.mavutil, whose dialect is chosen once
# per process, at its first import.
from autopilot.protocol import mavlink_dialect  # noqa: F401
import dronecan  # noqa: E402
from dronecan.transport import Frame, Transfer, TransferError

from autopilot.protocol import dronecan_fast as fast
from autopilot.scalars import unit_clip

_Message: Final = can.Message
_transfer_crc: Final = fast.transfer_crc

RAW_COMMAND: Final = "uavcan.equipment.esc.RawCommand"
ESC_STATUS: Final = "uavcan.equipment.esc.Status"
NODE_STATUS: Final = "uavcan.protocol.NodeStatus"

RAW_COMMAND_MAX: Final = 8191     # int14, symmetric as ArduPilot uses it
RAW_COMMAND_MAX_ESCS: Final = 20  # int14[<=20]

# libcanard's priority levels (0 highest .. 31 lowest)
PRIORITY_HIGH: Final = 8
PRIORITY_MEDIUM: Final = 16
PRIORITY_LOW: Final = 24

HEALTH_OK, HEALTH_WARNING, HEALTH_ERROR, HEALTH_CRITICAL = 0, 1, 2, 3
MODE_OPERATIONAL, MODE_INITIALIZATION, MODE_MAINTENANCE = 0, 1, 2
MODE_SOFTWARE_UPDATE, MODE_OFFLINE = 3, 7

_uavcan = dronecan.uavcan


def type_name(payload: Any) -> str:
    return dronecan.get_dronecan_data_type(payload).full_name


def _check_node_id(node_id: int) -> int:
    if not 1 <= int(node_id) <= 127:
        raise ValueError(f"node_id must be 1..127, got {node_id!r}")
    return int(node_id)


def reference_frames(payload: Any, node_id: int, transfer_id: int,
                     priority: int) -> list[can.Message]:
    """Any dronecan message as the frames of one transfer, built by the ``dronecan`` package."""
    transfer = Transfer(payload=payload, source_node_id=_check_node_id(node_id),
                        transfer_id=int(transfer_id) & 0x1F, transfer_priority=int(priority),
                        service_not_message=False)
    return [can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True)
            for f in transfer.to_frames()]


def _can_id(dtid: int, node_id: int, priority: int) -> int:
    if node_id.__class__ is not int or not 0 < node_id < 128:
        node_id = _check_node_id(node_id)
    return (int(priority) & 0x1F) << 24 | dtid << 8 | node_id      # fast.can_id, inline


def _fast_frames(dtid: int, base_crc: int, payload: bytes, node_id: int, transfer_id: int,
                 priority: int) -> list[can.Message]:
    ident = _can_id(dtid, node_id, priority)
    frames = fast.split_transfer(payload, int(transfer_id), base_crc)
    if len(frames) == 2:      # a six-ESC RawCommand, an esc.Status: spelled out, no
        # comprehension frame; this and the two-frame join in _decode hold the 6-ESC encode +
        # decode under 8 us (benchmarks/dronecan_codec.py: ~8.1 us with the general forms)
        return [_Message(0.0, ident, True, False, False, None, None, frames[0]),
                _Message(0.0, ident, True, False, False, None, None, frames[1])]
    return transfer_messages(ident, frames)


def command_to_raw(value: float) -> int:
    """-1..1 -> -8191..8191, clipped; NaN (and anything not a number) -> 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return 0
    if v != v:                  # NaN (math.isnan is a Python call when compiled)
        return 0
    return int(round(unit_clip(v) * RAW_COMMAND_MAX))


def encode_raw_command(commands: Sequence[float], node_id: int, transfer_id: int,
                       priority: int = PRIORITY_HIGH) -> list[can.Message]:
    """One RawCommand transfer; ``commands[k]`` (normalised -1..1) is ESC index k."""
    return encode_raw_values([command_to_raw(c) for c in commands], node_id, transfer_id,
                             priority)


def _check_raw(raw: Sequence[int]) -> Sequence[int]:
    if len(raw) > RAW_COMMAND_MAX_ESCS:
        raise ValueError(f"RawCommand carries at most {RAW_COMMAND_MAX_ESCS} ESCs, got {len(raw)}")
    if not len(raw):
        # an empty array would pack to zero bytes, which dronecan's Transfer treats as "no payload"
        raise ValueError("RawCommand needs at least one ESC")
    return raw


def encode_raw_values(raw: Sequence[int], node_id: int, transfer_id: int,
                      priority: int = PRIORITY_HIGH) -> list[can.Message]:
    """One RawCommand transfer of integers already scaled to -8191..8191 (``command_to_raw``)."""
    return _fast_frames(fast.RAW_COMMAND_DTID, fast.RAW_COMMAND_CRC,
                        fast.pack_raw_command(_check_raw(raw)), node_id, transfer_id, priority)


def raw_values_transfer(raw: Sequence[int], node_id: int, transfer_id: int,
                        priority: int = PRIORITY_HIGH) -> tuple[int, list[bytes]]:
    """``encode_raw_values`` as (29-bit CAN id, each frame's data): for a bus that writes bytes
    (``SocketcandBus.send_transfer``), with no ``can.Message`` built a frame."""
    return (_can_id(fast.RAW_COMMAND_DTID, node_id, priority),
            fast.split_transfer(fast.pack_raw_command(_check_raw(raw)), int(transfer_id),
                                fast.RAW_COMMAND_CRC))


def node_status_transfer(uptime_s: float, health: int, mode: int, node_id: int,
                         transfer_id: int, sub_mode: int = 0, vendor_status: int = 0,
                         priority: int = PRIORITY_LOW) -> tuple[int, list[bytes]]:
    """``encode_node_status`` as ``raw_values_transfer``'s (CAN id, each frame's data)."""
    v = _node_status_values(uptime_s, health, mode, sub_mode, vendor_status)
    # by position: a compiled call with ** goes through a dict
    payload = fast.pack_node_status(v[0], v[1], v[2], v[3], v[4])
    return (_can_id(fast.NODE_STATUS_DTID, node_id, priority),
            fast.split_transfer(payload, int(transfer_id), fast.NODE_STATUS_CRC))


def esc_status_transfer(esc_index: int, node_id: int, transfer_id: int, *, rpm: int = 0,
                        voltage: float = 0.0, current: float = 0.0, temperature_k: float = 0.0,
                        error_count: int = 0, power_rating_pct: int = 0,
                        priority: int = PRIORITY_MEDIUM) -> tuple[int, list[bytes]]:
    """``encode_esc_status`` as ``raw_values_transfer``'s (CAN id, each frame's data)."""
    v = _esc_status_values(esc_index, rpm, voltage, current, temperature_k, error_count,
                           power_rating_pct)
    payload = fast.pack_esc_status(v[0], v[1], v[2], v[3], v[4], v[5], v[6])   # by position
    return (_can_id(fast.ESC_STATUS_DTID, node_id, priority),
            fast.split_transfer(payload, int(transfer_id), fast.ESC_STATUS_CRC))


def transfer_messages(can_id: int, frames: Sequence[bytes]) -> list[can.Message]:
    """A transfer from ``raw_values_transfer`` and the like as python-can frames."""
    # positional: (timestamp, arbitration_id, is_extended_id, is_remote_frame, is_error_frame,
    # channel, dlc, data), ~40 % cheaper than the keywords on every frame of the hot path
    return [_Message(0.0, can_id, True, False, False, None, None, data) for data in frames]


def reference_raw_values(raw: Sequence[int], node_id: int, transfer_id: int,
                         priority: int = PRIORITY_HIGH) -> list[can.Message]:
    """``encode_raw_values`` by the ``dronecan`` package (the reference)."""
    msg = _uavcan.equipment.esc.RawCommand(cmd=[int(v) for v in _check_raw(raw)])
    return reference_frames(msg, node_id, transfer_id, priority)


# the fields of NodeStatus and esc.Status in DSDL order, dronecan_fast's packing order
_NODE_STATUS_FIELDS: Final = ("uptime_sec", "health", "mode", "sub_mode",
                              "vendor_specific_status_code")
_ESC_STATUS_FIELDS: Final = ("error_count", "voltage", "current", "temperature", "rpm",
                             "power_rating_pct", "esc_index")


def _node_status_values(uptime_s: float, health: int, mode: int, sub_mode: int,
                        vendor_status: int) -> tuple[int, int, int, int, int]:
    """NodeStatus's fields in _NODE_STATUS_FIELDS' order, held to their bits."""
    return (max(0, int(uptime_s)) & 0xFFFFFFFF, int(health) & 0x3, int(mode) & 0x7,
            int(sub_mode) & 0x7, int(vendor_status) & 0xFFFF)


def encode_node_status(uptime_s: float, health: int, mode: int, node_id: int, transfer_id: int,
                       sub_mode: int = 0, vendor_status: int = 0,
                       priority: int = PRIORITY_LOW) -> list[can.Message]:
    return transfer_messages(*node_status_transfer(uptime_s, health, mode, node_id, transfer_id,
                                                   sub_mode, vendor_status, priority))


def reference_node_status(uptime_s: float, health: int, mode: int, node_id: int,
                          transfer_id: int, sub_mode: int = 0, vendor_status: int = 0,
                          priority: int = PRIORITY_LOW) -> list[can.Message]:
    """``encode_node_status`` by the ``dronecan`` package (the reference)."""
    msg = _uavcan.protocol.NodeStatus(**dict(zip(_NODE_STATUS_FIELDS, _node_status_values(
        uptime_s, health, mode, sub_mode, vendor_status))))
    return reference_frames(msg, node_id, transfer_id, priority)


def _esc_status_values(esc_index: int, rpm: int, voltage: float, current: float,
                       temperature_k: float, error_count: int,
                       power_rating_pct: int) -> tuple[int, float, float, float, int, int, int]:
    """esc.Status's fields in _ESC_STATUS_FIELDS' order."""
    return (int(error_count), float(voltage), float(current), float(temperature_k), int(rpm),
            int(power_rating_pct), int(esc_index))


def encode_esc_status(esc_index: int, node_id: int, transfer_id: int, *, rpm: int = 0,
                      voltage: float = 0.0, current: float = 0.0, temperature_k: float = 0.0,
                      error_count: int = 0, power_rating_pct: int = 0,
                      priority: int = PRIORITY_MEDIUM) -> list[can.Message]:
    """An ESC's Status (what an ESC node, or a SITL stand-in, broadcasts)."""
    return transfer_messages(*esc_status_transfer(
        esc_index, node_id, transfer_id, rpm=rpm, voltage=voltage, current=current,
        temperature_k=temperature_k, error_count=error_count,
        power_rating_pct=power_rating_pct, priority=priority))


def reference_esc_status(esc_index: int, node_id: int, transfer_id: int, *, rpm: int = 0,
                         voltage: float = 0.0, current: float = 0.0, temperature_k: float = 0.0,
                         error_count: int = 0, power_rating_pct: int = 0,
                         priority: int = PRIORITY_MEDIUM) -> list[can.Message]:
    """``encode_esc_status`` by the ``dronecan`` package (the reference)."""
    msg = _uavcan.equipment.esc.Status(**dict(zip(_ESC_STATUS_FIELDS, _esc_status_values(
        esc_index, rpm, voltage, current, temperature_k, error_count, power_rating_pct))))
    return reference_frames(msg, node_id, transfer_id, priority)


class Decoded(NamedTuple):
    name: str               # e.g. "uavcan.equipment.esc.Status"
    source_node_id: int
    payload: Any            # fields as attributes: a dronecan CompoundValue, or dronecan_fast's
    transfer_id: int = 0    # the 5-bit transfer id of the tail bytes


# data type id -> (full name, its signature CRC) of the messages dronecan_fast decodes
_FAST_DECODERS: Final[dict[int, tuple[str, int]]] = {
    fast.RAW_COMMAND_DTID: (RAW_COMMAND, fast.RAW_COMMAND_CRC),
    fast.ESC_STATUS_DTID: (ESC_STATUS, fast.ESC_STATUS_CRC),
    fast.NODE_STATUS_DTID: (NODE_STATUS, fast.NODE_STATUS_CRC),
}


def _fast_unpack(dtid: int, payload: bytes) -> Any:
    """dronecan_fast's decoder for ``dtid`` (one of _FAST_DECODERS'); None for a payload it
    leaves to dronecan. Called by name: a decoder held in a table is a Python call when
    compiled."""
    if dtid == fast.RAW_COMMAND_DTID:
        return fast.unpack_raw_command(payload)
    if dtid == fast.ESC_STATUS_DTID:
        return fast.unpack_esc_status(payload)
    return fast.unpack_node_status(payload)


@dataclass
class ReassemblyStats:
    transfers: int = 0        # completed and decoded
    crc_errors: int = 0       # multi-frame transfer whose CRC did not match (corrupted frame)
    toggle_errors: int = 0    # toggle bit out of sequence (lost or repeated frame)
    transfer_id_errors: int = 0
    incomplete: int = 0       # a new start of transfer replaced an unfinished one
    orphans: int = 0          # continuation frame without a start
    unknown_type: int = 0
    decode_errors: int = 0    # any other TransferError or DSDL unpacking failure
    ignored: int = 0          # standard-id, remote, error or empty frames

    @property
    def dropped(self) -> int:
        return (self.crc_errors + self.toggle_errors + self.transfer_id_errors + self.incomplete
                + self.unknown_type + self.decode_errors)


class _Partial:
    """An unfinished multi-frame transfer (a plain slotted class: made for every transfer)."""
    __slots__ = ("transfer_id", "expected_toggle", "frames", "fd")

    def __init__(self, transfer_id: int):
        self.transfer_id = transfer_id
        self.expected_toggle = 0
        self.frames: list[bytes] = []     # each frame's data, tail byte included
        self.fd = False


class Reassembler:
    """Frames in (any order across nodes and data types), decoded transfers out.

    Transfers are keyed by the 29-bit CAN id (priority, data type, source node, service bits), so
    transfers from several nodes interleave freely; per key, frames must arrive in order, as the
    CAN bus delivers them. A transfer with a toggle, transfer id or CRC error is dropped and
    counted in ``stats``. Memory is bounded: one unfinished transfer per CAN id, at most
    ``max_partial`` of them. ``fast``: RawCommand, esc.Status and NodeStatus by ``dronecan_fast``.
    """

    def __init__(self, max_partial: int = 256, fast: bool = False):
        self.stats = ReassemblyStats()
        self.max_partial = max_partial
        self.fast = fast
        self._partial: dict[int, _Partial] = {}

    def push(self, msg: can.Message) -> Decoded | None:
        """Feed one frame; the decoded transfer if this frame completed one."""
        if msg.is_remote_frame or msg.is_error_frame:
            self.stats.ignored += 1
            return None
        return self.push_frame(msg.arbitration_id, msg.is_extended_id, bytes(msg.data),
                               bool(msg.is_fd))

    def push_frame(self, key: int, extended: bool, data: bytes, fd: bool = False) -> Decoded | None:
        """``push`` of a data frame's parts (a bus that hands out bytes: ``recv_raw``)."""
        if not data or not extended:
            self.stats.ignored += 1
            return None
        tail = data[-1]
        toggle = tail & 0x20
        partial = self._partial.get(key)
        if tail & 0xC0 == 0xC0 and not toggle:
            # a single-frame transfer (the common case): nothing to keep
            if partial is not None:
                del self._partial[key]
                self.stats.incomplete += 1
            return self._decode(key, [data], fd)
        if tail & 0x80:
            if partial is not None:
                self.stats.incomplete += 1
            if toggle:
                self._partial.pop(key, None)
                self.stats.toggle_errors += 1
                return None
            if partial is None and len(self._partial) >= self.max_partial:
                self._partial.pop(next(iter(self._partial)))
                self.stats.incomplete += 1
            partial = self._partial[key] = _Partial(tail & 0x1F)
        elif partial is None:
            self.stats.orphans += 1
            return None
        elif tail & 0x1F != partial.transfer_id:
            del self._partial[key]
            self.stats.transfer_id_errors += 1
            return None
        elif toggle != partial.expected_toggle:
            del self._partial[key]
            self.stats.toggle_errors += 1
            return None
        partial.frames.append(data)
        partial.fd = partial.fd or fd
        partial.expected_toggle ^= 0x20
        if not tail & 0x40:
            return None
        del self._partial[key]
        return self._decode(key, partial.frames, partial.fd)

    def feed(self, frames: Iterable[can.Message]) -> Iterator[Decoded]:
        for msg in frames:
            decoded = self.push(msg)
            if decoded is not None:
                yield decoded

    def _decode(self, key: int, frames: list[bytes], fd: bool) -> Decoded | None:
        # a message (not a service, bit 7) from a node (not anonymous, id 0), on classic CAN
        entry = _FAST_DECODERS.get(key >> 8 & 0xFFFF) if self.fast and not fd \
            and not key & 0x80 and key & 0x7F else None
        if entry is None:
            return self._decode_reference(key, frames, fd)
        name, base_crc = entry
        if len(frames) == 1:
            payload = frames[0][:-1]
        else:
            payload = frames[0][:-1] + frames[1][:-1] if len(frames) == 2 \
                else b"".join([f[:-1] for f in frames])
            if len(payload) < 2:      # no room for the CRC: dronecan's decode error
                return self._decode_reference(key, frames, fd)
            if payload[0] | payload[1] << 8 != _transfer_crc(payload[2:], base_crc):
                self.stats.crc_errors += 1
                return None
            payload = payload[2:]
        value = _fast_unpack(key >> 8 & 0xFFFF, payload)
        if value is None:             # not a length this message packs to: as dronecan says
            return self._decode_reference(key, frames, fd)
        self.stats.transfers += 1
        return fast.new_tuple(Decoded, (name, key & 0x7F, value, frames[0][-1] & 0x1F))

    def _decode_reference(self, key: int, frames: list[bytes], fd: bool) -> Decoded | None:
        transfer = Transfer()
        try:
            transfer.from_frames([Frame(message_id=key, data=f, canfd=fd) for f in frames])
        except TransferError as exc:
            text = str(exc)
            if text.startswith("CRC mismatch"):
                self.stats.crc_errors += 1
            elif text.startswith("Unrecognised"):
                self.stats.unknown_type += 1
            elif text.startswith("Toggle"):
                self.stats.toggle_errors += 1
            else:
                self.stats.decode_errors += 1
            return None
        except Exception:           # malformed DSDL payload (e.g. a truncated single frame)
            self.stats.decode_errors += 1
            return None
        self.stats.transfers += 1
        return Decoded(type_name(transfer.payload), transfer.source_node_id, transfer.payload,
                       transfer.transfer_id)


class BusReader:
    """The frames waiting on a python-can ``bus``, fed to ``reassembler``: by the bus's
    ``recv_raw`` when it has one (its bytes: no can.Message built, autopilot/outputs/socketcand.py
    and sitl/socketcand_hub.py), else by ``recv(timeout=0)``."""

    def __init__(self, bus: can.BusABC, reassembler: Reassembler):
        self.bus = bus
        self.reassembler = reassembler
        self._recv_raw = getattr(bus, "recv_raw", None)

    def next(self) -> tuple[bool, Decoded | None]:
        """(False, None) when no frame waits; else (True, the transfer the frame completed, or
        None). Never waits; raises what the bus raises."""
        if self._recv_raw is not None:
            frame = self._recv_raw()
            if frame is None:
                return False, None
            return True, self.reassembler.push_frame(frame[0], frame[1], frame[2])
        msg = self.bus.recv(timeout=0)
        if msg is None:
            return False, None
        return True, self.reassembler.push(msg)
