"""Simulated serial thruster board (the MK66 of the paper) on a Unix-domain socket or a pty.

The autopilot opens the board's end as its serial port (``SerialOutput`` over pyserial): the
socket's ``unix://@NAME`` URL (:class:`BoardSocket`, the default on one machine: see
autopilot/outputs/serial_urls/protocol_unix.py) or the pty's slave (:func:`open_pty`, a tty as
a USB serial adapter is one). It talks docs/serial_protocol.md to :class:`SimThrusterBoard`,
which holds the other end: it applies
each COMMAND (zeros unless armed), NACKs a COMMAND whose thruster count is not its own, runs
the 250 ms watchdog and sends STATUS at its own rate with the per-thruster fault bits of the
failures injected by ``fail``.

No clock of its own: every call takes ``now_s``, the simulation time. The file descriptor is
non-blocking and I/O never raises for the conditions of a pty nobody is reading (EAGAIN) or
nobody holds open (EIO): reads find nothing, writes are counted in ``write_errors``. With no
autopilot connected to the socket (``fd`` -1) the board's frames go nowhere, as a UART's with
nothing on the line.
"""
from __future__ import annotations

import errno
import itertools
import os
import socket
import sys
import tty
from typing import Callable, Final, Sequence

from autopilot.protocol import serial_frames as sl
from autopilot.protocol.transport import local_listener
from sitl.esc_nodes import Periodic, Watchdog, check_failure, status_period_s

_READ_CHUNK: Final = 4096
_NOTHING_TO_READ: Final = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EIO)
FAULTS_OF: Final = {"silent": sl.FAULT_ESC_NO_RESPONSE,
                    "fault": sl.FAULT_STALL | sl.FAULT_OVERCURRENT,
                    None: 0}

# master fd -> slave fd of the ptys open_pty made. The slave stays open here so that the master
# never reads EIO (no slave holder) while the autopilot closes and reopens the slave path.
_slave_fds: dict[int, int] = {}


def open_pty() -> tuple[int, str]:
    """A new pty: (master fd, non-blocking; slave path, raw mode). The slave fd is kept open in
    this module until :func:`close_pty` (or :meth:`SimThrusterBoard.close`)."""
    master, slave = os.openpty()
    tty.setraw(slave)                 # no echo, no line discipline: bytes pass as they are
    os.set_blocking(master, False)
    _slave_fds[master] = slave
    return master, os.ttyname(slave)


def close_pty(master_fd: int) -> None:
    """Close a pty from :func:`open_pty`, both ends; closing twice is harmless."""
    for fd in (_slave_fds.pop(master_fd, None), master_fd):
        if fd is None:
            continue
        try:
            os.close(fd)
        except OSError:
            pass


SERIAL_LINKS = ("local", "pty")      # the board on a Unix-domain socket, or on a pty
SERIAL_LINK = "local" if sys.platform.startswith("linux") else "pty"   # abstract names: Linux's
SERIAL_LINK_HELP = ("where the simulated thruster board listens: local (a Unix-domain socket, "
                    "the default on Linux) or pty (a pseudo-terminal, as a USB serial adapter)")
_socket_names = itertools.count()


class BoardSocket:
    """The board's end of a Unix-domain stream socket at a fresh abstract name (``url``: what
    the autopilot opens). One autopilot at a time: a connection is taken when there is none
    (``connect``), and given up when the autopilot closes its end (the board reads EOF), so a
    restarted autopilot connects again."""

    def __init__(self) -> None:
        name = f"\0osmc-rov-serial-{os.getpid()}-{next(_socket_names)}"
        listeners = local_listener(name)
        if not listeners:
            raise OSError("no abstract Unix-domain socket names on this system: "
                          "run the thruster board on a pty (--serial-link pty)")
        self.listener = listeners[0]
        self.listener.setblocking(False)
        self.url = "unix://@" + name[1:]
        self.conn: socket.socket | None = None

    def connect(self, board: "SimThrusterBoard") -> None:
        """Drop a connection the autopilot closed; take a waiting one when there is none."""
        if board.hung_up:
            self._drop(board)
        if self.conn is not None:
            return
        try:
            conn, _ = self.listener.accept()
        except BlockingIOError:
            return
        conn.setblocking(False)
        self.conn = conn
        board.fd = conn.fileno()

    def fds(self) -> list:
        """What wakes a wait: the connection's input, or a connection coming."""
        return [self.conn] if self.conn is not None else [self.listener]

    def _drop(self, board: "SimThrusterBoard") -> None:
        if self.conn is not None:
            self.conn.close()
        self.conn = None
        board.fd = -1
        board.hung_up = False

    def close(self, board: "SimThrusterBoard") -> None:
        self._drop(board)
        self.listener.close()


class SimThrusterBoard:
    """The board on file descriptor ``fd`` (a pty master, a connected socket, or -1: nobody
    connected yet) driving ``n_thrusters`` ESCs. ``hung_up``: the socket's far end closed;
    ``on_applied``: called with each COMMAND applied (a bench test records them: the class is
    compiled, config/compiled.py, and cannot be subclassed from interpreted code)."""

    def __init__(self, fd: int, n_thrusters: int, watchdog_s: float = sl.WATCHDOG_S,
                 status_rate_hz: float = 50.0):
        if not 1 <= n_thrusters <= sl.MAX_STATUS_THRUSTERS:
            raise ValueError(f"n_thrusters must be 1..{sl.MAX_STATUS_THRUSTERS}, got {n_thrusters}")
        period_s = status_period_s(status_rate_hz)
        self.fd = fd
        self.hung_up = False
        self.n = n_thrusters
        self.watchdog = Watchdog(watchdog_s)
        self.parser = sl.FrameParser()
        self.failures: list[str | None] = [None] * n_thrusters
        self.last_command_seq: int | None = None
        self.commands_applied = 0
        self.nacks_sent = 0
        self.status_sent = 0
        self.write_errors = 0
        self.seq = 0                       # the board's own frame counter (STATUS and NACK)
        self._status_due = Periodic(period_s)
        self._values = [0.0] * n_thrusters
        self._armed = False
        self._trip_unreported = False      # a trip no STATUS has carried yet
        self.on_applied: Callable[[sl.CommandFrame], None] | None = None   # a bench's recorder

    # -- reception ----------------------------------------------------------------------------
    def service(self, now_s: float) -> int:
        """Read every byte waiting, apply the COMMANDs at ``now_s`` (s); returns how many."""
        applied = 0
        for frame in self.parser.feed(self._read_all()):
            if isinstance(frame, sl.CommandFrame):
                applied += self._on_command(frame, now_s)
        return applied

    def _read_all(self) -> bytes:
        chunks = []
        while self.fd >= 0:
            try:
                data = os.read(self.fd, _READ_CHUNK)
            except ConnectionResetError:  # a socket's far end closed with our frames unread
                data = b""
            except OSError as exc:
                if exc.errno in _NOTHING_TO_READ:
                    break
                raise
            if not data:                  # EOF: a socket's far end closed (a pty gives EIO)
                self.hung_up = True
                break
            chunks.append(data)
            if len(data) < _READ_CHUNK:   # drained (a frame split later is read next time)
                break
        return b"".join(chunks)

    def _on_command(self, frame: sl.CommandFrame, now_s: float) -> int:
        if len(frame.commands) != self.n:
            self._write(sl.encode_nack(self.seq, frame.seq, sl.MSG_COMMAND, sl.NACK_BAD_COUNT))
            self.nacks_sent += 1
            return 0
        self._values = list(frame.commands)
        self._armed = frame.armed
        self.watchdog.feed(now_s)
        self.last_command_seq = frame.seq
        self.commands_applied += 1
        if self.on_applied is not None:
            self.on_applied(frame)
        return 1

    # -- outputs ------------------------------------------------------------------------------
    def _update_watchdog(self, now_s: float) -> None:
        trips = self.watchdog.trips
        self.watchdog.expired(now_s)
        if self.watchdog.trips != trips:
            self._trip_unreported = True

    @property
    def watchdog_tripped(self) -> bool:
        """Whether the watchdog holds the thrusters at zero (as of the last update)."""
        return self.watchdog.tripped

    @property
    def watchdog_trips(self) -> int:
        return self.watchdog.trips

    def commands(self, now_s: float) -> list[float]:
        """What each thruster is driven with at ``now_s`` (-1..1): zeros when disarmed, never
        commanded or after ``watchdog_s`` without a valid COMMAND; 0 for a failed thruster."""
        self._update_watchdog(now_s)
        if not self._armed or self.watchdog.tripped:          # never commanded: not armed
            return [0.0] * self.n
        return [0.0 if fail is not None else v for v, fail in zip(self._values, self.failures)]

    def fail(self, index: int, kind: str | None) -> None:
        """Fail thruster ``index``: "silent" (its ESC does not answer: FAULT_ESC_NO_RESPONSE,
        no telemetry), "fault" (FAULT_STALL | FAULT_OVERCURRENT), None (healthy); failed
        thrusters are driven with 0."""
        check_failure(kind)
        if not 0 <= index < self.n:
            raise ValueError(f"thruster index must be 0..{self.n - 1}, got {index}")
        self.failures[index] = kind

    # -- transmission -------------------------------------------------------------------------
    def publish_status(self, now_s: float, rpm: Sequence[float], current_a: Sequence[float],
                       voltage_v: float, temperature_c: float = 20.0) -> bool:
        """Write a STATUS if one is due at ``now_s`` (s); returns whether it was (attempted).

        ``rpm`` and ``current_a`` (A) hold one value per thruster; ``voltage_v`` (V) is the
        supply, ``temperature_c`` (deg C) every ESC's. A silent thruster reports only its fault
        bit (the board cannot measure what its ESC does not tell). Board flag bit 0 is set while
        the watchdog holds, and in the first STATUS after a trip that cleared in between.
        """
        if len(rpm) < self.n or len(current_a) < self.n:
            raise ValueError(f"need {self.n} rpm and current values, got {len(rpm)} and "
                             f"{len(current_a)}")
        self._update_watchdog(now_s)
        if not self._status_due.due(now_s):
            return False
        thrusters = [self._thruster_status(f, r, i, voltage_v, temperature_c)
                     for f, r, i in zip(self.failures, rpm, current_a)]
        flags = sl.BOARD_FLAG_WATCHDOG if self.watchdog.tripped or self._trip_unreported else 0
        self._write(sl.encode_status(self.seq, thrusters, flags))
        self._trip_unreported = False
        self.status_sent += 1
        return True

    @staticmethod
    def _thruster_status(failure: str | None, rpm: float, current_a: float, voltage_v: float,
                         temperature_c: float) -> tuple[int, int, int, int, int]:
        """A thruster's STATUS fields, in ``sl.ThrusterStatus``'s order (a plain tuple: a
        NamedTuple's constructor runs interpreted, six times a STATUS)."""
        faults = FAULTS_OF[failure]
        if failure == "silent":
            return (0, 0, 0, 0, faults)
        return (int(round(rpm)), int(round(1000 * voltage_v)), int(round(1000 * current_a)),
                int(round(temperature_c)), faults)

    def _write(self, frame: bytes) -> None:
        # the board's sequence counts every frame it sends (docs/serial_protocol.md)
        self.seq = (self.seq + 1) & 0xFF
        if self.fd < 0:
            return
        try:
            written = os.write(self.fd, frame)
        except OSError:               # EAGAIN: nobody reads and the pty is full; EIO: no slave
            self.write_errors += 1
            return
        if written < len(frame):      # the tail is lost: the autopilot's parser resynchronises
            self.write_errors += 1

    def close(self) -> None:
        """Close the pty (both ends if it came from :func:`open_pty`); a socket's connection is
        its :class:`BoardSocket`'s to close."""
        close_pty(self.fd)
