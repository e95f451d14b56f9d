"""``rov-can-monitor``: candump for the thruster bus, decoded as DroneCAN transfers.

One line per transfer: the time since start (s), the source node, the type's short name and its
fields::

    12.345 node 10 RawCommand cmd=[4096, -2048, 0, 0, 0, 0]
    12.400 node 20 esc.Status esc 0 rpm 1200 12.1 V 3.2 A 31.0 C errors 0
    12.500 node 20 NodeStatus uptime 12 s health OK mode OPERATIONAL

other types by name with all their fields (``name=value``). ``--json``: one JSON object per
line instead (``t``, ``node``, ``type`` (full name), ``name`` (short), ``fields`` as DSDL
defines them: esc.Status temperature in kelvin; NaN as null). ``--raw`` adds each CAN frame.
At exit (``--count``, ``--duration``, Ctrl-C) a summary line: frames, transfers, CRC errors
and the other drops of :class:`~autopilot.protocol.dronecan_codec.Reassembler`.

The bus opens as the autopilot opens it (:func:`autopilot.outputs.can.open_bus`:
socketcand with TCP_NODELAY, socketcan at the bitrate ``ip link`` set). ``udp_multicast`` is
refused: it sends every frame to a multicast group, off this machine. Exit codes: 0, 1 when the
bus cannot be opened or fails, 2 for a usage error.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from dataclasses import asdict
from typing import Any, Callable, TextIO

import can

# MAVLink 2 before dronecan: dronecan imports pymavlink.mavutil, whose dialect is chosen once
# per process, at its first import.
from autopilot.protocol import mavlink_dialect  # noqa: F401
import dronecan  # noqa: E402

from autopilot.outputs.can import open_bus as open_can_bus
from autopilot.protocol import dronecan_codec as codec
from autopilot.protocol.thruster_bus import CanConfig

REFUSED_INTERFACES = ("udp_multicast",)
POLL_S = 0.25                   # longest blocking read: a duration ends on time

SHORT_NAMES = {codec.RAW_COMMAND: "RawCommand", codec.ESC_STATUS: "esc.Status",
               codec.NODE_STATUS: "NodeStatus"}
_PREFIXES = ("uavcan.equipment.", "uavcan.protocol.", "uavcan.")
HEALTH_NAMES = {codec.HEALTH_OK: "OK", codec.HEALTH_WARNING: "WARNING",
                codec.HEALTH_ERROR: "ERROR", codec.HEALTH_CRITICAL: "CRITICAL"}
MODE_NAMES = {codec.MODE_OPERATIONAL: "OPERATIONAL", codec.MODE_INITIALIZATION: "INITIALIZATION",
              codec.MODE_MAINTENANCE: "MAINTENANCE",
              codec.MODE_SOFTWARE_UPDATE: "SOFTWARE_UPDATE", codec.MODE_OFFLINE: "OFFLINE"}
KELVIN_0C = 273.15


# ---------------------------------------------------------------- formatting (pure)

def short_name(full_name: str) -> str:
    """"RawCommand", "esc.Status", "NodeStatus"; others without the ``uavcan.*`` prefix."""
    if full_name in SHORT_NAMES:
        return SHORT_NAMES[full_name]
    for prefix in _PREFIXES:
        if full_name.startswith(prefix):
            return full_name[len(prefix):]
    return full_name


def plain(value: Any) -> Any:
    """A dronecan value as dicts, lists, str, int, float and bool (string-like arrays that
    hold text as str). dronecan's own ``to_json_compatible_object`` fails on those arrays."""
    if isinstance(value, dronecan.transport.CompoundValue):
        fields = dronecan.get_fields(value)
        if dronecan.is_union(value):
            active = dronecan.get_active_union_field(value) or next(iter(fields))
            return {active: plain(getattr(value, active))}
        return {name: plain(getattr(value, name)) for name, field in fields.items()
                if not isinstance(field, dronecan.transport.VoidValue)}
    if isinstance(value, dronecan.transport.ArrayValue):
        if dronecan.get_dronecan_data_type(value).is_string_like:
            data = bytes(value)
            if all(32 <= b < 127 or b in b"\t\r\n" for b in data):
                return data.decode("ascii")
        return [plain(v) for v in value]
    return value


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}={_fmt(v)}" for k, v in value.items()) + "}"
    if isinstance(value, str):
        return repr(value)
    return str(value)


def _esc_status(p: Any) -> str:
    return (f"esc {p.esc_index} rpm {p.rpm} {p.voltage:.1f} V {p.current:.1f} A "
            f"{p.temperature - KELVIN_0C:.1f} C errors {p.error_count}")


def _node_status(p: Any) -> str:
    return (f"uptime {p.uptime_sec} s health {HEALTH_NAMES.get(p.health, p.health)} "
            f"mode {MODE_NAMES.get(p.mode, p.mode)}")


def _fields(p: Any) -> str:
    return " ".join(f"{k}={_fmt(v)}" for k, v in plain(p).items())


_BODIES: dict[str, Callable[[Any], str]] = {codec.ESC_STATUS: _esc_status,
                                           codec.NODE_STATUS: _node_status}


def describe(decoded: codec.Decoded) -> str:
    """``node 20 esc.Status esc 0 rpm 1200 12.1 V 3.2 A 31.0 C errors 0`` (no time)."""
    body = _BODIES.get(decoded.name, _fields)(decoded.payload)
    head = f"node {decoded.source_node_id} {short_name(decoded.name)}"
    return f"{head} {body}" if body else head


def _json_safe(value: Any) -> Any:
    """NaN and infinities -> None: strict JSON has no such numbers."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    return value


def as_dict(decoded: codec.Decoded) -> dict:
    """``{"node", "type" (full name), "name" (short), "fields"}``, JSON-ready."""
    return {"node": decoded.source_node_id, "type": decoded.name,
            "name": short_name(decoded.name), "fields": _json_safe(plain(decoded.payload))}


def describe_frame(msg: can.Message) -> str:
    """``frame 0C04060A [8] 00 10 00 F8 FF 03 00 C0`` (the id in hex, as candump)."""
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    return f"frame {ident} [{len(msg.data)}] {bytes(msg.data).hex(' ').upper()}".rstrip()


def frame_dict(msg: can.Message) -> dict:
    return {"id": msg.arbitration_id, "extended": bool(msg.is_extended_id),
            "data": bytes(msg.data).hex()}


_OTHER_DROPS = ("toggle_errors", "transfer_id_errors", "incomplete", "unknown_type",
                "decode_errors")
_STRAY_FRAMES = ("orphans", "ignored")     # frames, not transfers: not counted as drops


def _listed(counts: dict[str, int], keys: tuple[str, ...]) -> str:
    return ", ".join(f"{k} {counts[k]}" for k in keys if counts[k])


def summary(stats: codec.ReassemblyStats, frames: int) -> str:
    """``--- 120 frames, 40 transfers, 1 CRC errors, 2 other drops (incomplete 2); orphans 1``
    (the parts in brackets and after ";" only when not zero)."""
    counts = asdict(stats)
    drops, stray = _listed(counts, _OTHER_DROPS), _listed(counts, _STRAY_FRAMES)
    return (f"--- {frames} frames, {stats.transfers} transfers, {stats.crc_errors} CRC errors, "
            f"{stats.dropped - stats.crc_errors} other drops"
            + (f" ({drops})" if drops else "") + (f"; {stray}" if stray else ""))


def summary_dict(stats: codec.ReassemblyStats, frames: int) -> dict:
    return {"summary": {"frames": frames, **asdict(stats), "dropped": stats.dropped}}


# ---------------------------------------------------------------- the loop

def _emit(out: TextIO, as_json: bool, text: str, obj: dict) -> None:
    print(json.dumps(obj) if as_json else text, file=out, flush=True)


def monitor(bus: can.BusABC, out: TextIO, count: int | None = None,
            duration_s: float | None = None, raw: bool = False, as_json: bool = False,
            clock: Callable[[], float] = time.monotonic) -> int:
    """Print the transfers on ``bus`` to ``out`` until ``count`` of them, ``duration_s``
    seconds (on ``clock``) or Ctrl-C, then the summary line; returns the transfers printed.
    A bus error (can.CanError, OSError) ends it too, and propagates after the summary."""
    reassembler = codec.Reassembler()
    frames = 0
    start = clock()
    try:
        while count is None or reassembler.stats.transfers < count:
            wait = POLL_S
            if duration_s is not None:
                wait = min(wait, duration_s - (clock() - start))
                if wait <= 0.0:
                    break
            msg = bus.recv(timeout=wait)
            if msg is None:
                continue
            frames += 1
            t = round(clock() - start, 3)
            if raw:
                _emit(out, as_json, f"{t:.3f} {describe_frame(msg)}",
                      {"t": t, "frame": frame_dict(msg)})
            decoded = reassembler.push(msg)
            if decoded is not None:
                _emit(out, as_json, f"{t:.3f} {describe(decoded)}", {"t": t, **as_dict(decoded)})
    except KeyboardInterrupt:
        pass                                       # Ctrl-C: a normal end
    finally:
        _emit(out, as_json, summary(reassembler.stats, frames),
              summary_dict(reassembler.stats, frames))
    return reassembler.stats.transfers


# ---------------------------------------------------------------- command line

def _positive(kind: type) -> Callable[[str], Any]:
    def parse(text: str):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return value
    parse.__name__ = kind.__name__
    return parse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rov-can-monitor",
                                description="Show the DroneCAN transfers on a CAN bus, decoded.")
    p.add_argument("--interface", default="socketcan",
                   help="python-can interface: socketcan (default), virtual, socketcand, slcan, "
                        "... (udp_multicast is refused)")
    p.add_argument("--channel", default="can0", help="CAN channel (default can0)")
    p.add_argument("--host", default="127.0.0.1", help="socketcand host (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=29536, help="socketcand port (default 29536)")
    p.add_argument("--bitrate", type=_positive(int), default=1_000_000,
                   help="bit/s for interfaces that set it (default 1000000; socketcan: ip link)")
    p.add_argument("--count", type=_positive(int), help="stop after N transfers")
    p.add_argument("--duration", type=_positive(float), help="stop after S seconds")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--raw", action="store_true", help="print the CAN frames as well")
    return p


def open_bus(args: argparse.Namespace) -> can.BusABC:
    """The bus as the autopilot opens it; can.CanError / OSError / ... if it cannot."""
    config = CanConfig(interface=args.interface, channel=args.channel, bitrate=args.bitrate,
                       host=args.host, port=args.port)
    # python-can's socketcand retries a refused connection for 10 s, logging a warning per
    # attempt in a busy loop; the one error line after it says enough
    retries = logging.getLogger("can.interfaces.socketcand")
    level = retries.level
    retries.setLevel(logging.ERROR)
    try:
        return open_can_bus(config)
    finally:
        retries.setLevel(level)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.interface.lower() in REFUSED_INTERFACES:
        parser.error(f"--interface {args.interface} is refused: it sends every frame to a "
                     "multicast group, off this machine (use virtual or socketcand)")
    try:
        bus = open_bus(args)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        print(f"rov-can-monitor: cannot open {args.interface} bus {args.channel!r}: "
              f"{_one_line(exc)}", file=sys.stderr)
        return 1
    try:
        monitor(bus, sys.stdout, args.count, args.duration, args.raw, args.json)
    except (can.CanError, OSError) as exc:
        print(f"rov-can-monitor: bus error: {_one_line(exc)}", file=sys.stderr)
        return 1
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
