"""Serial output: the thruster driver over the framed autopilot <-> thruster-board protocol
(docs/serial_protocol.md; the frames are autopilot/protocol/serial_frames.py).

:class:`SerialOutput` is the :class:`~autopilot.outputs.ThrusterOutput` over any port that has
``write`` and a ``read`` that does not wait (a ``serial.Serial`` with ``timeout=0``, a pty).
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple, Optional, Sequence

from autopilot.messages import ThrusterReport
from autopilot.protocol.transport import READ_CHUNK
from autopilot.scalars import isfinite
from autopilot.protocol.serial_frames import (BOARD_FLAG_WATCHDOG, FAULT_ESC_NO_RESPONSE,
                                              WATCHDOG_S, AckFrame, FrameParser, NackFrame,
                                              StatusFrame, ThrusterStatus, command_frame,
                                              finite_to_int16, new_tuple)


class BoardReport(NamedTuple):
    """The latest STATUS for one thruster, with the time it arrived (``poll``'s clock); made
    with ``new_tuple`` (a compiled dataclass's ``__init__`` ran interpreted, six a STATUS)."""
    status: ThrusterStatus
    last_seen_s: float


class SerialOutput:
    """ThrusterOutput over the framed serial link to the thruster board.

    ``port`` is anything with ``write(bytes)`` and a ``read(n)`` that returns what is waiting,
    up to ``n`` bytes, without waiting (pySerial's ``timeout=0``: open a real one with
    :func:`open_port`). Reading so is one call a tick; asking ``in_waiting`` first cost a second
    (an interpreted property around an ioctl, a third of the driver's poll). ``send`` writes one
    COMMAND per call (zeros and flags 0 when disarmed); ``stop`` writes a disarmed all-zero
    COMMAND. ``poll`` reads what is waiting and files each STATUS into ``thrusters`` (index ->
    :class:`BoardReport`). I/O errors on write are counted (``write_errors``, ``last_error``)
    rather than raised: the control loop keeps running and the board's 250 ms watchdog stops the
    thrusters if the commands stop arriving.
    """

    def __init__(self, port, n_thrusters: Optional[int] = None, clock=time.monotonic):
        self.port = port
        self.n = n_thrusters
        self.clock = clock
        self.parser = FrameParser()
        self.seq = 0
        self.sent = 0
        self.write_errors = 0
        self.read_errors = 0
        self.nonfinite_commands = 0
        self.last_error: Optional[BaseException] = None
        self.last_time_s = 0.0
        self.thrusters: dict[int, BoardReport] = {}   # typed: the fields read as a tuple's items
        self.board_flags = 0
        self.watchdog_trips = 0          # STATUS frames reporting the watchdog tripped
        self.last_status_s: Optional[float] = None
        self.last_status_seq: Optional[int] = None
        self.status_lost = 0             # STATUS frames missed, from sequence gaps
        self.acks: list = []             # ACK / NACK frames seen since the last clear
        self._reports: list[ThrusterReport] | None = None

    # ThrusterOutput -----------------------------------------------------------------
    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        if self.n is None:
            self.n = len(commands)
        raw = [0] * self.n
        if armed:
            for i in range(min(self.n, len(commands))):
                raw[i] = self._int16(commands[i])
        self.last_time_s = time_s
        self._write(command_frame(self.seq, raw, armed))

    def _int16(self, command) -> int:
        """A thruster's command on the wire; what is not a finite number is counted and sent 0."""
        try:
            c = float(command)
        except (TypeError, ValueError):
            c = math.nan
        if not isfinite(c):
            self.nonfinite_commands += 1
            return 0
        return finite_to_int16(c)

    def stop(self) -> None:
        self.send(self.last_time_s, [0.0] * (self.n or 0), armed=False)

    # link ---------------------------------------------------------------------------
    def _write(self, frame: bytes) -> None:
        self.seq = (self.seq + 1) & 0xFF
        try:
            self.port.write(frame)
            self.sent += 1
        except (OSError, ValueError) as exc:     # SerialException is an OSError; closed: ValueError
            self.write_errors += 1
            self.last_error = exc

    def poll(self, now_s: Optional[float] = None) -> list:
        """Read whatever is waiting, decode it, update the table; returns the decoded frames."""
        now = self.clock() if now_s is None else now_s
        try:                  # the port is non-blocking (timeout 0): what is there, at once
            data = self.port.read(READ_CHUNK)
        except (OSError, ValueError) as exc:
            self.read_errors += 1
            self.last_error = exc
            return []
        frames = self.parser.feed(data) if data else []
        for f in frames:
            if isinstance(f, StatusFrame):
                self._on_status(f, now)
            elif isinstance(f, (AckFrame, NackFrame)):
                self.acks.append(f)
                del self.acks[:-32]
        return frames

    def _on_status(self, f: StatusFrame, now: float) -> None:
        if self.last_status_seq is not None:
            self.status_lost += (f.seq - self.last_status_seq - 1) & 0xFF
        self.last_status_seq = f.seq
        self.last_status_s = now
        self.board_flags = f.flags
        if f.watchdog_tripped:
            self.watchdog_trips += 1
        for i, t in enumerate(f.thrusters):
            self.thrusters[i] = new_tuple(BoardReport, (t, now))
        self._reports = None

    @property
    def last_sequence(self) -> int:
        """Sequence number of the last COMMAND written (what a lockstep echo names)."""
        return (self.seq - 1) & 0xFF

    def reports(self, now_s: float) -> list[ThrusterReport]:
        """Per thruster: the board's last STATUS for it. A thruster whose ESC the board reports
        not responding counts as never heard (silent); any other fault bit as faulted."""
        if self._reports is None or len(self._reports) != (self.n or 0):
            self._reports = self._build_reports()     # again only when a STATUS came
        return self._reports

    def _build_reports(self) -> list[ThrusterReport]:
        out = []
        for i in range(self.n or 0):
            r = self.thrusters.get(i)
            if r is None or r.status.faults & FAULT_ESC_NO_RESPONSE:
                out.append(ThrusterReport(i, None))
                continue
            t = r.status
            out.append(ThrusterReport(i, r.last_seen_s, bool(t.faults), float(t.rpm),
                                      t.voltage_mV / 1000.0, t.current_mA / 1000.0,
                                      float(t.temperature_C)))
        return out

    def reset_faults(self) -> None:
        """Nothing to unlatch: the board's fault bits say what holds now."""

    def silent(self, now_s: float, timeout_s: float = 2 * WATCHDOG_S) -> bool:
        """True when no STATUS has arrived in the last ``timeout_s`` (or none ever)."""
        return self.last_status_s is None or now_s - self.last_status_s > timeout_s

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.board_flags & BOARD_FLAG_WATCHDOG)

    @property
    def faults(self) -> dict:
        """Thruster index -> fault bits, for the thrusters that report any."""
        return {i: r.status.faults for i, r in self.thrusters.items() if r.status.faults}

    def close(self) -> None:
        try:
            self.port.close()
        except (OSError, ValueError, AttributeError):
            pass


URL_HANDLERS = "autopilot.outputs.serial_urls"      # unix:// (the SITL's thruster board)


def open_port(device: str, baudrate: int = 115200):
    """A non-blocking pyserial port for :class:`SerialOutput` (8N1, no flow control): a device
    path, or any of pySerial's URLs and ours (``unix://``, autopilot/outputs/serial_urls/)."""
    import serial    # pyserial: only needed on the vehicle, not for the protocol itself

    if URL_HANDLERS not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(URL_HANDLERS)
    return serial.serial_for_url(device, baudrate=baudrate, timeout=0, write_timeout=0.01)
