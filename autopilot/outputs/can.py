"""CAN output (DESIGN 4.6): DroneCAN ESCs driven by uavcan.equipment.esc.RawCommand.

``CanOutput`` implements ThrusterOutput on any python-can bus (socketcan on the Pi, ``virtual``
in tests): one RawCommand per ``send`` (zeros when disarmed), NodeStatus at 1 Hz on the caller's
``time_s`` clock, and ``poll`` to read the ESCs' Status into a per-ESC table that
``silent_escs`` and ``faulted_escs`` expose to the runtime's failure detection. The bus is the
caller's: CanOutput never opens or shuts it (``open_bus`` opens one from a ``CanConfig``).

Thruster i is ESC ``esc_map[i]``, commanded ``direction[i] * scale[i] * commands[i]`` clipped to
-1..1 and scaled to -8191..8191; ESC indices that no thruster maps to are sent 0.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Sequence

import can

from autopilot.messages import ThrusterReport
from autopilot.outputs.socketcand import SocketcandBus
from autopilot.protocol import dronecan_codec as codec
from autopilot.protocol.thruster_bus import CanConfig

NODE_STATUS_PERIOD_S: Final = 1.0  # uavcan.protocol.NodeStatus.MAX_BROADCASTING_PERIOD_MS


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
                 *, n_thrusters: int | None = None, max_new_errors: int | None = 1,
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
        # socketcand's bus moves bytes (autopilot/outputs/socketcand.py): no can.Message a frame
        self._send_transfer = getattr(bus, "send_transfer", None)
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
        self.reassembler = codec.Reassembler(fast=True)
        self.reader = codec.BusReader(bus, self.reassembler)
        self.escs: dict[int, EscStatus] = {}
        self.nodes: dict[int, NodeInfo] = {}
        self._reports: list[ThrusterReport] | None = None

    # -- ThrusterOutput ---------------------------------------------------------------------
    def esc_commands(self, commands: Sequence[float], armed: bool) -> list[float]:
        """Thruster commands -> per-ESC-index normalised commands (direction, scale, map)."""
        out = [0.0] * self.n_escs
        if armed:
            for i, esc in enumerate(self.esc_map):
                c = float(commands[i]) if i < len(commands) else 0.0
                out[esc] = 0.0 if c != c else self.direction[i] * self.scale[i] * c   # NaN: 0
        return out

    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        self._clock(time_s)
        esc = self.esc_commands(commands, armed)
        self.last_raw = [codec.command_to_raw(c) for c in esc]
        can_id, frames = codec.raw_values_transfer(self.last_raw, self.node_id, self.raw_tid)
        self._transmit(can_id, frames)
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
        if self._reports is None:           # built again only when a Status changed them
            self._reports = self._build_reports()
        return self._reports

    def _build_reports(self) -> list[ThrusterReport]:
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
        can_id, frames = codec.node_status_transfer(uptime, self.health, codec.MODE_OPERATIONAL,
                                                    self.node_id, self.status_tid)
        self._transmit(can_id, frames)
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
                got, decoded = self.reader.next()
            except (can.CanError, OSError):     # bus gone or down: the status goes stale
                break
            if not got:
                break
            if decoded is not None:
                self._handle(decoded, now)
                done += 1
        return done

    def _handle(self, d: codec.Decoded, now: float) -> None:
        p = d.payload
        if d.name == codec.ESC_STATUS:
            self._reports = None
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
        self._reports = None

    # -- internals ----------------------------------------------------------------------------
    def _clock(self, time_s: float) -> None:
        if self.t0_s is None:
            self.t0_s = time_s
        self.last_time_s = time_s

    def _transmit(self, can_id: int, frames: list[bytes]) -> None:
        """One transfer: its CAN id and each frame's data."""
        try:
            if self._send_transfer is not None:     # one write for the transfer (socketcand)
                self._send_transfer(can_id, frames)
                return
            for msg in codec.transfer_messages(can_id, frames):
                self.bus.send(msg, timeout=self.send_timeout_s)
        except (can.CanError, OSError):
            # a full TX queue, bus-off or a bus server gone (socketcand raises the socket's
            # OSError) must not stop the control loop; counted, and the next cycle's
            # command supersedes this one
            self.tx_errors += 1


def open_bus(config: CanConfig) -> can.BusABC:
    """The configured python-can bus (raises can.CanError / OSError if it cannot open); its
    ``shutdown`` closes it after the final zero command (a socketcand one gracefully)."""
    if config.interface == "virtual":
        return can.Bus(interface="virtual", channel=config.channel)
    if config.interface == "socketcand":
        return SocketcandBus(config.channel, config.host, config.port, local=config.local)
    if config.interface == "socketcan":
        return can.Bus(interface="socketcan", channel=config.channel)   # bitrate: ip link
    return can.Bus(interface=config.interface, channel=config.channel, bitrate=config.bitrate)


def make_output(config: CanConfig, bus: can.BusABC, **kwargs) -> CanOutput:
    """The driver on ``bus`` with the config's node id, wiring and fault rule."""
    kwargs.setdefault("max_new_errors", config.max_new_errors)
    kwargs.setdefault("require_status", config.require_status)
    return CanOutput(bus, config.node_id, config.esc_map, config.direction, config.scale, **kwargs)
