"""DroneCAN codec on python-can frames: the ``dronecan`` package as encoder/decoder only.

``dronecan.transport.Transfer`` does the DSDL (de)serialisation, the multi-frame split with the
transfer CRC, the tail byte (start/end of transfer, toggle bit, 5-bit transfer id) and the CRC
check on reassembly. The bus stays in python-can's hands: dronecan 1.0.27's own python-can
driver (``dronecan.driver``, ``dronecan.make_node``) mis-handles ``flush_tx_buffer`` and takes its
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

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, NamedTuple, Sequence

import can

# MAVLink 2 before dronecan: dronecan imports pymavlink.mavutil, whose dialect is chosen once
# per process, at its first import.
from autopilot.protocol import mavlink_dialect  # noqa: F401
import dronecan  # noqa: E402
from dronecan.transport import Frame, Transfer, TransferError

RAW_COMMAND = "uavcan.equipment.esc.RawCommand"
ESC_STATUS = "uavcan.equipment.esc.Status"
NODE_STATUS = "uavcan.protocol.NodeStatus"

RAW_COMMAND_MAX = 8191          # int14, symmetric as ArduPilot uses it
RAW_COMMAND_MAX_ESCS = 20       # int14[<=20]

# libcanard's priority levels (0 highest .. 31 lowest)
PRIORITY_HIGH = 8
PRIORITY_MEDIUM = 16
PRIORITY_LOW = 24

HEALTH_OK, HEALTH_WARNING, HEALTH_ERROR, HEALTH_CRITICAL = 0, 1, 2, 3
MODE_OPERATIONAL, MODE_INITIALIZATION, MODE_MAINTENANCE = 0, 1, 2
MODE_SOFTWARE_UPDATE, MODE_OFFLINE = 3, 7

_uavcan = dronecan.uavcan


def type_name(payload: Any) -> str:
    return dronecan.get_dronecan_data_type(payload).full_name


def _to_messages(payload: Any, node_id: int, transfer_id: int, priority: int) -> list[can.Message]:
    if not 1 <= int(node_id) <= 127:
        raise ValueError(f"node_id must be 1..127, got {node_id!r}")
    transfer = Transfer(payload=payload, source_node_id=int(node_id),
                        transfer_id=int(transfer_id) & 0x1F, transfer_priority=int(priority),
                        service_not_message=False)
    return [can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True)
            for f in transfer.to_frames()]


def command_to_raw(value: float) -> int:
    """-1..1 -> -8191..8191, clipped; NaN (and anything not a number) -> 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return 0
    if math.isnan(v):
        return 0
    v = min(1.0, max(-1.0, v))
    return int(round(v * RAW_COMMAND_MAX))


def encode_raw_command(commands: Sequence[float], node_id: int, transfer_id: int,
                       priority: int = PRIORITY_HIGH) -> list[can.Message]:
    """One RawCommand transfer; ``commands[k]`` (normalised -1..1) is ESC index k."""
    return encode_raw_values([command_to_raw(c) for c in commands], node_id, transfer_id,
                             priority)


def encode_raw_values(raw: Sequence[int], node_id: int, transfer_id: int,
                      priority: int = PRIORITY_HIGH) -> list[can.Message]:
    """One RawCommand transfer of values already scaled to -8191..8191 (``command_to_raw``)."""
    if len(raw) > RAW_COMMAND_MAX_ESCS:
        raise ValueError(f"RawCommand carries at most {RAW_COMMAND_MAX_ESCS} ESCs, got {len(raw)}")
    if not len(raw):
        # an empty array would pack to zero bytes, which Transfer treats as "no payload"
        raise ValueError("RawCommand needs at least one ESC")
    msg = _uavcan.equipment.esc.RawCommand(cmd=list(raw))
    return _to_messages(msg, node_id, transfer_id, priority)


def encode_node_status(uptime_s: float, health: int, mode: int, node_id: int, transfer_id: int,
                       sub_mode: int = 0, vendor_status: int = 0,
                       priority: int = PRIORITY_LOW) -> list[can.Message]:
    msg = _uavcan.protocol.NodeStatus(uptime_sec=max(0, int(uptime_s)) & 0xFFFFFFFF,
                                      health=int(health) & 0x3, mode=int(mode) & 0x7,
                                      sub_mode=int(sub_mode) & 0x7,
                                      vendor_specific_status_code=int(vendor_status) & 0xFFFF)
    return _to_messages(msg, node_id, transfer_id, priority)


def encode_esc_status(esc_index: int, node_id: int, transfer_id: int, *, rpm: int = 0,
                      voltage: float = 0.0, current: float = 0.0, temperature_k: float = 0.0,
                      error_count: int = 0, power_rating_pct: int = 0,
                      priority: int = PRIORITY_MEDIUM) -> list[can.Message]:
    """An ESC's Status (what an ESC node, or a SITL stand-in, broadcasts)."""
    msg = _uavcan.equipment.esc.Status(error_count=int(error_count), voltage=float(voltage),
                                       current=float(current), temperature=float(temperature_k),
                                       rpm=int(rpm), power_rating_pct=int(power_rating_pct),
                                       esc_index=int(esc_index))
    return _to_messages(msg, node_id, transfer_id, priority)


class Decoded(NamedTuple):
    name: str               # e.g. "uavcan.equipment.esc.Status"
    source_node_id: int
    payload: Any            # the dronecan CompoundValue (fields as attributes)
    transfer_id: int = 0    # the 5-bit transfer id of the tail bytes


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


@dataclass
class _Partial:
    transfer_id: int
    expected_toggle: int
    frames: list = field(default_factory=list)


class Reassembler:
    """Frames in (any order across nodes and data types), decoded transfers out.

    Transfers are keyed by the 29-bit CAN id (priority, data type, source node, service bits), so
    transfers from several nodes interleave freely; per key, frames must arrive in order, as the
    CAN bus delivers them. A transfer with a toggle, transfer id or CRC error is dropped and
    counted in ``stats``. Memory is bounded: one unfinished transfer per CAN id, at most
    ``max_partial`` of them.
    """

    def __init__(self, max_partial: int = 256):
        self.stats = ReassemblyStats()
        self.max_partial = max_partial
        self._partial: dict[int, _Partial] = {}

    def push(self, msg: can.Message) -> Decoded | None:
        """Feed one frame; the decoded transfer if this frame completed one."""
        data = bytes(msg.data)
        if (not msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or not data):
            self.stats.ignored += 1
            return None
        key = msg.arbitration_id
        tail = data[-1]
        start, end, toggle, tid = bool(tail & 0x80), bool(tail & 0x40), tail & 0x20, tail & 0x1F
        partial = self._partial.get(key)
        if start:
            if partial is not None:
                self.stats.incomplete += 1
            if toggle:
                self._partial.pop(key, None)
                self.stats.toggle_errors += 1
                return None
            if partial is None and len(self._partial) >= self.max_partial:
                self._partial.pop(next(iter(self._partial)))
                self.stats.incomplete += 1
            partial = self._partial[key] = _Partial(tid, 0)
        elif partial is None:
            self.stats.orphans += 1
            return None
        elif tid != partial.transfer_id:
            del self._partial[key]
            self.stats.transfer_id_errors += 1
            return None
        elif toggle != partial.expected_toggle:
            del self._partial[key]
            self.stats.toggle_errors += 1
            return None
        partial.frames.append(Frame(message_id=key, data=data, canfd=bool(msg.is_fd)))
        partial.expected_toggle ^= 0x20
        if not end:
            return None
        del self._partial[key]
        return self._decode(partial.frames)

    def feed(self, frames: Iterable[can.Message]) -> Iterator[Decoded]:
        for msg in frames:
            decoded = self.push(msg)
            if decoded is not None:
                yield decoded

    def _decode(self, frames: list) -> Decoded | None:
        transfer = Transfer()
        try:
            transfer.from_frames(frames)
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
