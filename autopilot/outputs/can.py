"""CAN output (DESIGN 4.6): DroneCAN ESCs driven by uavcan.equipment.esc.RawCommand.

``CanOutput`` implements ThrusterOutput on any python-can bus (socketcan on the Pi, ``virtual``
in tests): one RawCommand per ``send`` (zeros when disarmed), NodeStatus at 1 Hz on the caller's
``time_s`` clock, and ``poll`` to read the ESCs' Status into a per-ESC table that
``silent_escs`` and ``faulted_escs`` expose to the runtime's failure detection. The bus is the
caller's: CanOutput never opens or shuts it (``CanConfig.open_bus`` opens one from config).

Thruster i is ESC ``esc_map[i]``, commanded ``direction[i] * scale[i] * commands[i]`` clipped to
-1..1 and scaled to -8191..8191; ESC indices that no thruster maps to are sent 0.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Sequence

import can

from autopilot.messages import ThrusterReport
from autopilot.protocol import dronecan_codec as codec
from config.loader import Section

NODE_STATUS_PERIOD_S = 1.0      # uavcan.protocol.NodeStatus.MAX_BROADCASTING_PERIOD_MS


@dataclass
class EscStatus:
    esc_index: int
    source_node_id: int = 0
    rpm: int = 0
    voltage: float = 0.0
    current: float = 0.0
    temperature_k: float = 0.0
    power_rating_pct: int = 0
    error_count: int = 0
    first_error_count: int = 0     # error_count in the first Status seen (the baseline)
    last_seen_s: float | None = None
    messages: int = 0


@dataclass
class NodeInfo:
    node_id: int
    uptime_s: int
    health: int
    mode: int
    last_seen_s: float


class CanOutput:
    def __init__(self, bus: can.BusABC, node_id: int = 10, esc_map: Sequence[int] | None = None,
                 direction: Sequence[int] | None = None, scale: Sequence[float] | None = None,
                 *, n_thrusters: int | None = None, max_new_errors: int = 1,
                 error_limit: int | None = None, send_timeout_s: float = 0.005,
                 require_status: bool = True):
        if esc_map is None:
            if n_thrusters is None:
                raise ValueError("give esc_map or n_thrusters")
            esc_map = range(n_thrusters)
        self.esc_map = tuple(int(e) for e in esc_map)
        n = len(self.esc_map)
        if n == 0:
            raise ValueError("esc_map is empty")
        if len(set(self.esc_map)) != n or not all(0 <= e < codec.RAW_COMMAND_MAX_ESCS for e in self.esc_map):
            raise ValueError(f"esc_map must hold distinct indices 0..19, got {self.esc_map}")
        self.direction = tuple(float(d) for d in (direction if direction is not None else [1] * n))
        self.scale = tuple(float(s) for s in (scale if scale is not None else [1.0] * n))
        if len(self.direction) != n or len(self.scale) != n:
            raise ValueError("esc_map, direction and scale must have the same length")
        if not all(d in (1.0, -1.0) for d in self.direction):
            raise ValueError(f"direction entries must be +1 or -1, got {self.direction}")
        if not 1 <= int(node_id) <= 127:
            raise ValueError(f"node_id must be 1..127, got {node_id}")
        self.bus = bus
        self.node_id = int(node_id)
        self.n = n
        self.n_escs = max(self.esc_map) + 1
        self.max_new_errors = max_new_errors
        self.error_limit = error_limit
        self.send_timeout_s = send_timeout_s
        self.require_status = require_status

        self.raw_tid = 0
        self.status_tid = 0
        self.t0_s: float | None = None
        self.last_time_s = 0.0
        self.last_node_status_s: float | None = None
        self.health = codec.HEALTH_OK
        self.last_raw: list[int] = [0] * self.n_escs
        self.tx_errors = 0
        self.reassembler = codec.Reassembler()
        self.escs: dict[int, EscStatus] = {}
        self.nodes: dict[int, NodeInfo] = {}

    # -- ThrusterOutput ---------------------------------------------------------------------
    def esc_commands(self, commands: Sequence[float], armed: bool) -> list[float]:
        """Thruster commands -> per-ESC-index normalised commands (direction, scale, map)."""
        out = [0.0] * self.n_escs
        if armed:
            for i, esc in enumerate(self.esc_map):
                c = float(commands[i]) if i < len(commands) else 0.0
                out[esc] = 0.0 if math.isnan(c) else self.direction[i] * self.scale[i] * c
        return out

    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        self._clock(time_s)
        esc = self.esc_commands(commands, armed)
        self.last_raw = [codec.command_to_raw(c) for c in esc]
        self._transmit(codec.encode_raw_values(self.last_raw, self.node_id, self.raw_tid))
        self.raw_tid = (self.raw_tid + 1) & 0x1F
        if self.last_node_status_s is None or time_s - self.last_node_status_s >= NODE_STATUS_PERIOD_S \
                or time_s < self.last_node_status_s:
            self.send_node_status(time_s)

    def stop(self) -> None:
        self.send(self.last_time_s, [0.0] * self.n, armed=False)

    @property
    def last_sequence(self) -> int:
        """Transfer id of the last RawCommand sent (what a lockstep echo names)."""
        return (self.raw_tid - 1) & 0x1F

    def reports(self, now_s: float) -> list[ThrusterReport] | None:
        """Per thruster (frame order): what its ESC's Status last said, in the thruster's sense;
        None when the Status is not required (no health verdicts, no ESC telemetry)."""
        if not self.require_status:
            return None
        faulted = set(self.faulted_escs())
        out = []
        for i, esc in enumerate(self.esc_map):
            st = self.escs.get(esc)
            if st is None:
                out.append(ThrusterReport(i, None))
                continue
            out.append(ThrusterReport(i, st.last_seen_s, esc in faulted, self.direction[i] * st.rpm,
                                      st.voltage, st.current,
                                      st.temperature_k - 273.15 if st.temperature_k > 0 else None,
                                      st.error_count))
        return out

    def send_node_status(self, time_s: float) -> None:
        uptime = time_s - (self.t0_s if self.t0_s is not None else time_s)
        self._transmit(codec.encode_node_status(uptime, self.health, codec.MODE_OPERATIONAL,
                                                self.node_id, self.status_tid))
        self.status_tid = (self.status_tid + 1) & 0x1F
        self.last_node_status_s = time_s

    # -- reception ----------------------------------------------------------------------------
    def poll(self, now_s: float | None = None, max_frames: int = 1000) -> int:
        """Read the frames already waiting (never blocks); returns the transfers decoded."""
        now = self.last_time_s if now_s is None else now_s
        if now_s is not None:
            self._clock(now_s)
        done = 0
        for _ in range(max_frames):
            try:
                msg = self.bus.recv(timeout=0)
            except (can.CanError, OSError):     # bus gone or down: the status goes stale
                break
            if msg is None:
                break
            decoded = self.reassembler.push(msg)
            if decoded is not None:
                self._handle(decoded, now)
                done += 1
        return done

    def _handle(self, d: codec.Decoded, now: float) -> None:
        p = d.payload
        if d.name == codec.ESC_STATUS:
            idx = int(p.esc_index)
            st = self.escs.get(idx)
            if st is None:
                st = self.escs[idx] = EscStatus(idx, first_error_count=int(p.error_count))
            st.source_node_id = d.source_node_id
            st.rpm = int(p.rpm)
            st.voltage = float(p.voltage)
            st.current = float(p.current)
            st.temperature_k = float(p.temperature)
            st.power_rating_pct = int(p.power_rating_pct)
            st.error_count = int(p.error_count)
            st.last_seen_s = now
            st.messages += 1
        elif d.name == codec.NODE_STATUS:
            self.nodes[d.source_node_id] = NodeInfo(d.source_node_id, int(p.uptime_sec),
                                                    int(p.health), int(p.mode), now)

    # -- failure detection --------------------------------------------------------------------
    def silent_escs(self, now_s: float, timeout_s: float = 0.5) -> list[int]:
        """Mapped ESC indices with no Status for ``timeout_s`` (never heard: since the first send)."""
        start = self.t0_s if self.t0_s is not None else now_s
        out = []
        for esc in sorted(self.esc_map):
            st = self.escs.get(esc)
            last = st.last_seen_s if st is not None and st.last_seen_s is not None else start
            if now_s - last > timeout_s:
                out.append(esc)
        return out

    def faulted_escs(self) -> list[int]:
        """Mapped ESC indices whose error_count rose by ``max_new_errors`` since first heard,
        or reached ``error_limit``."""
        out = []
        for esc in sorted(self.esc_map):
            st = self.escs.get(esc)
            if st is None:
                continue
            rose = self.max_new_errors is not None and \
                st.error_count - st.first_error_count >= self.max_new_errors
            over = self.error_limit is not None and st.error_count >= self.error_limit
            if rose or over:
                out.append(esc)
        return out

    def reset_faults(self) -> None:
        """Take every ESC's error count as the new baseline (on disarm: a pilot who re-arms
        after a fault accepts that ESC back until its count rises again)."""
        for st in self.escs.values():
            st.first_error_count = st.error_count

    # -- internals ----------------------------------------------------------------------------
    def _clock(self, time_s: float) -> None:
        if self.t0_s is None:
            self.t0_s = time_s
        self.last_time_s = time_s

    def _transmit(self, frames: list[can.Message]) -> None:
        for msg in frames:
            try:
                self.bus.send(msg, timeout=self.send_timeout_s)
            except (can.CanError, OSError):
                # a full TX queue, bus-off or a bus server gone (socketcand raises the socket's
                # OSError) must not stop the control loop; counted, and the next cycle's
                # command supersedes this one
                self.tx_errors += 1
                return


# python-can backends a vehicle or a bench uses (udp_multicast is left out on purpose: it
# sends to a multicast group, off this machine's loopback).
_INTERFACES = ("socketcan", "virtual", "slcan", "pcan", "kvaser", "vector", "gs_usb", "serial",
               "socketcand")


@dataclass(frozen=True)
class CanConfig:
    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000
    node_id: int = 10
    esc_map: tuple[int, ...] = ()
    direction: tuple[int, ...] = ()
    scale: tuple[float, ...] = ()
    host: str = "127.0.0.1"          # socketcand only
    port: int = 29536                # socketcand only
    status_timeout_s: float = 0.5
    max_new_errors: int = 1
    require_status: bool = True      # False: ESCs without telemetry (or none, on a bench bus)

    @classmethod
    def from_section(cls, section: Section, n_thrusters: int | None = None) -> "CanConfig":
        """Keys: interface, channel, bitrate, node_id, esc_map (required unless ``n_thrusters``
        is given: then 0..n-1), direction (+1/-1 each, default all +1), scale (> 0 each or one
        number for all, default 1); host and port (socketcand), status_timeout_s,
        max_new_errors, require_status (false: the ESCs' Status is not used, so no thruster is
        ever taken out and no ESC telemetry is sent: ESCs without telemetry, a bench bus)."""
        interface = section.string("interface", "socketcan", choices=_INTERFACES)
        channel = section.raw("channel", "can0")
        if isinstance(channel, bool) or not isinstance(channel, (str, int)):
            raise section.fail("channel", f"must be a string or an integer, got {channel!r}")
        bitrate = section.integer("bitrate", 1_000_000, minimum=10_000)
        if bitrate > 1_000_000:
            raise section.fail("bitrate", f"must be <= 1000000 (classic CAN), got {bitrate}")
        node_id = section.integer("node_id", 10, minimum=1)
        if node_id > 127:
            raise section.fail("node_id", f"must be <= 127, got {node_id}")

        default_map = list(range(n_thrusters)) if n_thrusters is not None else ...
        esc_map = section.raw("esc_map", default_map)
        if not isinstance(esc_map, (list, tuple)) or not esc_map:
            raise section.fail("esc_map", f"must be a non-empty list of ESC indices, got {esc_map!r}")
        for i, e in enumerate(esc_map):
            if isinstance(e, bool) or not isinstance(e, int) or not 0 <= e < codec.RAW_COMMAND_MAX_ESCS:
                raise section.fail(f"esc_map[{i}]", f"must be an integer 0..19, got {e!r}")
        if len(set(esc_map)) != len(esc_map):
            raise section.fail("esc_map", f"must not repeat an ESC index, got {esc_map!r}")
        n = len(esc_map)
        if n_thrusters is not None and n != n_thrusters:
            raise section.fail("esc_map", f"must have one entry per thruster ({n_thrusters}), got {n}")

        direction = section.vector("direction", n, [1] * n)
        for i, d in enumerate(direction):
            if d not in (1.0, -1.0):
                raise section.fail(f"direction[{i}]", f"must be 1 or -1, got {d!r}")
        scale = section.vector("scale", n, [1.0] * n, positive=True)
        host = section.string("host", "127.0.0.1")
        port = section.integer("port", 29536, minimum=0)
        if port > 65535:
            raise section.fail("port", f"must be <= 65535, got {port}")
        return cls(interface, str(channel), bitrate, node_id, tuple(esc_map),
                   tuple(int(d) for d in direction), tuple(scale), host, port,
                   section.number("status_timeout_s", 0.5, positive=True),
                   section.integer("max_new_errors", 1, minimum=1),
                   section.boolean("require_status", True))

    def open_bus(self) -> can.BusABC:
        """The configured python-can bus (raises can.CanError / OSError if it cannot open)."""
        if self.interface == "virtual":
            return can.Bus(interface="virtual", channel=self.channel)
        if self.interface == "socketcand":
            # python-can's client warns on every TCP read that ends mid-message, which is
            # ordinary stream behaviour; keep its errors only
            logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
            # tcp_tune: TCP_NODELAY, else Nagle holds each small frame for the previous ACK
            return can.Bus(interface="socketcand", channel=self.channel, host=self.host,
                           port=self.port, tcp_tune=True)
        if self.interface == "socketcan":
            return can.Bus(interface="socketcan", channel=self.channel)   # bitrate: ip link
        return can.Bus(interface=self.interface, channel=self.channel, bitrate=self.bitrate)

    def make_output(self, bus: can.BusABC, **kwargs) -> CanOutput:
        kwargs.setdefault("max_new_errors", self.max_new_errors)
        kwargs.setdefault("require_status", self.require_status)
        return CanOutput(bus, self.node_id, self.esc_map, self.direction, self.scale, **kwargs)
