"""Simulated DroneCAN ESC nodes (the simulator's side of the CAN output, DESIGN 4.6).

:class:`EscBus` sits on a python-can bus (``virtual`` in-process, a vcan or a real one) as a set
of ESC nodes: it takes the autopilot's ``uavcan.equipment.esc.RawCommand`` (through the same
``dronecan_codec.Reassembler`` as the autopilot, so a corrupted transfer is dropped on its CRC)
and broadcasts each node's ``uavcan.equipment.esc.Status`` and ``uavcan.protocol.NodeStatus``.
Each :class:`SimEsc` holds its command under the ESC's 250 ms watchdog and can be failed
("silent": a dead node; "fault": a stalled or over-current ESC that keeps reporting).

No clock of its own: every call takes ``now_s``, the simulation time.
"""
from __future__ import annotations

import math
from typing import Final, Sequence

import can

from autopilot.protocol import dronecan_codec as codec

FAILURES = ("silent", "fault", None)
NODE_STATUS_PERIOD_S: Final = 1.0  # uavcan.protocol.NodeStatus at 1 Hz
SEND_TIMEOUT_S: Final = 0.0    # never wait for room on the bus: the simulation loop must not stall
_TIME_EPS_S: Final = 1e-9      # simulation times are sums of float steps: 0.1 may be 0.0999999


def check_failure(kind: str | None) -> None:
    """Raise ValueError unless ``kind`` is one of FAILURES."""
    if kind not in FAILURES:
        raise ValueError(f"failure kind must be one of {FAILURES}, got {kind!r}")


def status_period_s(status_rate_hz: float) -> float:
    """The period of a status stream at ``status_rate_hz`` (ValueError unless > 0)."""
    if not status_rate_hz > 0.0:
        raise ValueError(f"status_rate_hz must be > 0, got {status_rate_hz}")
    return 1.0 / status_rate_hz


class Periodic:
    """A fixed-rate schedule on the caller's clock: ``due(now_s)`` is True once per period.

    The first call is due at once, or ``delay_s`` (0 <= delay < period) after it; later ones
    keep the phase (period after period) unless the clock jumped by more than a period either
    way, which restarts the schedule from ``now_s``.
    """

    def __init__(self, period_s: float, delay_s: float = 0.0):
        if not period_s > 0.0:
            raise ValueError(f"period must be > 0 s, got {period_s}")
        if not 0.0 <= delay_s < period_s:
            raise ValueError(f"delay must be in [0, period), got {delay_s} s")
        self.period_s = period_s
        self.delay_s = delay_s
        self.started = False
        self.next_s = 0.0             # a float, never None: compiled, it stays unboxed

    def due(self, now_s: float) -> bool:
        nxt, period = self.next_s, self.period_s
        if not self.started:
            self.started = True
            delayed = self.delay_s > 0.0
            self.next_s = now_s + (self.delay_s if delayed else period)
            return not delayed
        if now_s < nxt - period - _TIME_EPS_S or now_s >= nxt + period:
            self.next_s = now_s + period          # the clock jumped: restart from now
            return True
        if now_s < nxt - _TIME_EPS_S:
            return False
        self.next_s = nxt + period
        return True


class Watchdog:
    """The thruster end's command timeout on the caller's clock: ``expired(now_s)`` once more
    than ``timeout_s`` has passed since the last ``feed``, until the next one; never before the
    first feed (it guards a command stream, not the boot). ``trips`` counts each silence once."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.fed_s: float | None = None
        self.tripped = False
        self.trips = 0

    def feed(self, now_s: float) -> None:
        self.fed_s = now_s
        self.tripped = False

    def reset(self) -> None:
        """Back to never fed (a node that reboots)."""
        self.fed_s, self.tripped = None, False

    def expired(self, now_s: float) -> bool:
        if not self.tripped and self.fed_s is not None and now_s - self.fed_s > self.timeout_s:
            self.tripped = True
            self.trips += 1
        return self.tripped


class SimEsc:
    """One ESC: the last RawCommand value, held for ``watchdog_s``, and its failure state."""

    def __init__(self, esc_index: int, node_id: int, watchdog_s: float = 0.25):
        if not 1 <= int(node_id) <= 127:
            raise ValueError(f"node_id must be 1..127, got {node_id}")
        self.esc_index = int(esc_index)
        self.node_id = int(node_id)
        self.watchdog = Watchdog(watchdog_s)
        self.failure: str | None = None
        self.error_count = 0           # as sent in Status: cumulative, like a real ESC's
        self.commands_taken = 0
        self._command = 0.0            # normalised, -1..1

    @property
    def watchdog_trips(self) -> int:
        return self.watchdog.trips

    @property
    def silent(self) -> bool:
        return self.failure == "silent"

    @property
    def faulted(self) -> bool:
        return self.failure == "fault"

    def on_raw(self, raw: int, now_s: float) -> None:
        """Take a RawCommand value (-8191..8191) received at ``now_s`` (s); a dead node is deaf."""
        if self.silent:
            return
        self._command = min(1.0, max(-1.0, raw / codec.RAW_COMMAND_MAX))
        self.watchdog.feed(now_s)
        self.commands_taken += 1

    def output(self, now_s: float) -> float:
        """The command (-1..1) the ESC drives at ``now_s``: 0 if never commanded, if the last
        command is older than ``watchdog_s`` (one trip counted per silence), or if failed."""
        if self.silent or self.watchdog.expired(now_s):      # never commanded: 0 already
            return 0.0
        return 0.0 if self.faulted else self._command

    def fail(self, kind: str | None) -> None:
        """Inject a failure: "silent" (dead: drives 0, no Status, deaf), "fault" (drives 0,
        error_count rises with every Status), None (healthy again). A dead node forgets its
        command, as on a reboot."""
        check_failure(kind)
        if kind == "silent":
            self._command = 0.0
            self.watchdog.reset()
        self.failure = kind

    def next_error_count(self) -> int:
        """The error_count for the Status being sent now: one more than the last while faulted."""
        if self.faulted:
            self.error_count += 1
        return self.error_count


class _Node:
    """One ESC's DroneCAN node state: schedules and per-data-type transfer ids. ``phase``
    (0..1): where in each period its broadcasts fall, after the first publish."""

    def __init__(self, esc: SimEsc, status_period_s: float, phase: float = 0.0):
        self.esc = esc
        self.status_due = Periodic(status_period_s, phase * status_period_s)
        self.node_status_due = Periodic(NODE_STATUS_PERIOD_S, phase * NODE_STATUS_PERIOD_S)
        self.status_tid = 0
        self.node_status_tid = 0
        self.start_s: float | None = None      # the first publish: uptime 0


class EscBus:
    """The ESC nodes on ``bus``: ESC index k is node ``node_id_base + k``.

    ``service`` takes the RawCommands from ``autopilot_node_id``, ``outputs`` gives what each ESC
    drives (in ``esc_indices`` order), ``publish_status`` broadcasts the telemetry the simulator
    hands it. The nodes' broadcasts are spread over each period (node j of n at j/n of it), as
    ESCs with clocks of their own send theirs: not all six Status in one tick, which made every
    tenth of a second a burst of 18 frames for the hub to write and the autopilot to read. The
    bus is the caller's: EscBus never opens or shuts it.
    """

    def __init__(self, bus: can.BusABC, esc_indices: Sequence[int], node_id_base: int = 20,
                 autopilot_node_id: int = 10, status_rate_hz: float = 10.0,
                 watchdog_s: float = 0.25):
        indices = tuple(int(k) for k in esc_indices)
        if not indices or len(set(indices)) != len(indices) \
                or not all(0 <= k < codec.RAW_COMMAND_MAX_ESCS for k in indices):
            raise ValueError(f"esc_indices must be distinct indices 0..19, got {indices}")
        period_s = status_period_s(status_rate_hz)
        self.bus = bus
        self.esc_indices = indices
        self.autopilot_node_id = int(autopilot_node_id)
        self.escs = {k: SimEsc(k, node_id_base + k, watchdog_s) for k in indices}
        self._nodes = [_Node(self.escs[k], period_s, j / len(indices))
                       for j, k in enumerate(indices)]
        self.reassembler = codec.Reassembler(fast=True)
        self.reader = codec.BusReader(bus, self.reassembler)
        # the hub's node bus takes a transfer's bytes (sitl/socketcand_hub.py): no can.Message
        self._send_transfer = getattr(bus, "send_transfer", None)
        self.last_command_tid: int | None = None
        self.commands_received = 0
        self.tx_frames = 0
        self.tx_errors = 0
        self.rx_errors = 0

    # -- reception ----------------------------------------------------------------------------
    def service(self, now_s: float) -> int:
        """Read every frame waiting (never blocks) and apply the RawCommands at ``now_s`` (s);
        returns the number of RawCommand transfers taken."""
        taken = 0
        while True:
            try:
                got, decoded = self.reader.next()
            except can.CanError:
                self.rx_errors += 1
                break
            if not got:
                break
            if decoded is not None and decoded.name == codec.RAW_COMMAND \
                    and decoded.source_node_id == self.autopilot_node_id:
                self._apply(decoded, now_s)
                taken += 1
        return taken

    def _apply(self, decoded: codec.Decoded, now_s: float) -> None:
        cmd: tuple[int, ...] = tuple(decoded.payload.cmd)    # typed: its items read natively
        for k, esc in self.escs.items():
            if k < len(cmd):             # beyond the array: no command, as a real ESC
                esc.on_raw(cmd[k], now_s)
        self.last_command_tid = decoded.transfer_id
        self.commands_received += 1

    def outputs(self, now_s: float) -> list[float]:
        """What each ESC drives at ``now_s`` (-1..1), in ``esc_indices`` order."""
        return [self.escs[k].output(now_s) for k in self.esc_indices]

    def fail(self, esc_index: int, kind: str | None) -> None:
        """Fail ESC ``esc_index``: "silent", "fault" or None (see :meth:`SimEsc.fail`)."""
        if esc_index not in self.escs:
            raise ValueError(f"no ESC index {esc_index} on this bus (have {self.esc_indices})")
        self.escs[esc_index].fail(kind)

    # -- transmission -------------------------------------------------------------------------
    def publish_status(self, now_s: float, rpm: Sequence[float], current_a: Sequence[float],
                       voltage_v: float, temperature_k: float = 293.15) -> int:
        """Broadcast the Status of every ESC due at ``now_s`` (s) and the 1 Hz NodeStatus.

        ``rpm`` and ``current_a`` (A) hold one value per ESC in ``esc_indices`` order; the rpm
        sign is set by the ESC's command (its own sense of rotation, after the autopilot's
        direction mapping). ``voltage_v`` (V) is the common supply. Silent ESCs send nothing.
        Returns the number of transfers sent (or attempted: send errors are only counted).
        """
        n = len(self.esc_indices)
        if len(rpm) < n or len(current_a) < n:
            raise ValueError(f"need {n} rpm and current values, got {len(rpm)} and "
                             f"{len(current_a)}")
        sent = 0
        for node, r, i in zip(self._nodes, rpm, current_a):
            esc = node.esc
            if esc.silent:
                node.start_s = None          # back from the dead, it reboots: uptime from 0
                continue
            if node.start_s is None:
                node.start_s = now_s
            if node.status_due.due(now_s):
                self._send_status(node, now_s, r, i, voltage_v, temperature_k)
                sent += 1
            if node.node_status_due.due(now_s):
                self._send_node_status(node, now_s)
                sent += 1
        return sent

    def _send_status(self, node: _Node, now_s: float, rpm: float, current_a: float,
                     voltage_v: float, temperature_k: float) -> None:
        esc = node.esc
        command = esc.output(now_s)
        signed_rpm = math.copysign(abs(rpm), command) if command else rpm
        can_id, frames = codec.esc_status_transfer(
            esc.esc_index, esc.node_id, node.status_tid, rpm=int(round(signed_rpm)),
            voltage=voltage_v, current=current_a, temperature_k=temperature_k,
            error_count=esc.next_error_count(), power_rating_pct=int(round(100 * abs(command))))
        self._transmit(can_id, frames)
        node.status_tid = (node.status_tid + 1) & 0x1F

    def _send_node_status(self, node: _Node, now_s: float) -> None:
        esc = node.esc
        health = codec.HEALTH_WARNING if esc.faulted else codec.HEALTH_OK
        start_s = node.start_s if node.start_s is not None else now_s   # set by publish_status
        can_id, frames = codec.node_status_transfer(now_s - start_s, health,
                                                    codec.MODE_OPERATIONAL, esc.node_id,
                                                    node.node_status_tid)
        self._transmit(can_id, frames)
        node.node_status_tid = (node.node_status_tid + 1) & 0x1F

    def _transmit(self, can_id: int, frames: list[bytes]) -> None:
        """One transfer: its CAN id and each frame's data."""
        if self._send_transfer is not None:      # the hub's node bus: all frames or none
            try:
                self._send_transfer(can_id, frames)
                self.tx_frames += len(frames)
            except can.CanError:
                self.tx_errors += 1
            return
        for msg in codec.transfer_messages(can_id, frames):
            try:
                self.bus.send(msg, timeout=SEND_TIMEOUT_S)
                self.tx_frames += 1
            except can.CanError:
                # the rest of a broken transfer is useless to the receiver: drop it, count it
                self.tx_errors += 1
                return
