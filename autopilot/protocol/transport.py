"""The MAVLink byte-stream skeleton the sensor links and the SITL's lockstep server share:
waiting for input, one parser per connection, reads parsed with the bad bytes counted.

Raw sockets and ports with pymavlink's bare codec rather than ``mavutil``: its ``tcp:`` client
spins on EOF and its auto-reconnect blocks, its ``tcpin`` cannot accept a second client after
the first disconnects, and the runtime wants files it can select() on beside the GCS links.
"""
from __future__ import annotations

import select
import socket
import time
from typing import Any

from autopilot.protocol.frames import parse
from autopilot.protocol.mavlink_dialect import mavlink

# A tick's messages are a few hundred bytes; what a read leaves is read on the next. Asking for
# 64 KiB made every read ~2 us dearer (the allocation, then its shrink to what came).
READ_CHUNK = 4096


def local_address(port: int) -> str:
    """The lockstep server's Unix-domain name beside its TCP port ``port`` (Linux's abstract
    namespace: no file to clean up, gone with the process). Two processes on one machine
    exchange a tick's messages over it in about half the kernel time of loopback TCP
    (benchmarks/sitl_speed.py measures both); TCP stays the link between two machines."""
    return f"\0osmc-rov-lockstep-{port}"


def socketcand_local_address(port: int) -> str:
    """The SITL's CAN hub's Unix-domain name beside its socketcand TCP ``port`` (the
    autopilot's socketcand client with ``local``)."""
    return f"\0osmc-rov-socketcand-{port}"


def local_listener(name: str, backlog: int = 1) -> list[socket.socket]:
    """A Unix-domain listener at the abstract ``name`` (``local_address`` and the like); none
    where the system has no abstract names (not Linux) or the name is taken."""
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        listener.bind(name)
    except OSError:
        listener.close()
        return []
    listener.listen(backlog)
    return [listener]


def wait_readable(fds: list, timeout_s: float, spin_s: float = 0.0) -> list:
    """The readable ones of ``fds``: polled without sleeping for ``spin_s`` first, then a
    select for up to ``timeout_s``. A blocked process takes tens of microseconds to wake, twice
    per lockstep tick; spinning (a core per process) is what lets a faster-than-real-time SITL
    run at many times real time. Leave ``spin_s`` 0 on the vehicle."""
    deadline = time.perf_counter() + spin_s
    while time.perf_counter() < deadline:
        ready = select.select(fds, [], [], 0.0)[0]
        if ready:
            return ready
    return select.select(fds, [], [], timeout_s)[0]


def new_parser(sysid: int, compid: int) -> mavlink.MAVLink:
    """A codec for one connection, fresh for each (a half message from before a loss must not
    swallow the first good one)."""
    mav = mavlink.MAVLink(None, sysid, compid)
    mav.robust_parsing = True       # line noise becomes BAD_DATA, counted, never an exception
    return mav


class MavlinkStream:
    """One MAVLink stream (``stream``: a socket or a serial port, None when down) and its codec
    ``mav``; ``bad_bytes`` counts what did not parse. A subclass that connects gives ``_open``
    (raises OSError while the other end is not there) and may note failures in ``_failed``."""

    retry_s = 0.1             # between attempts to connect

    def __init__(self, sysid: int, compid: int, light: dict | None = None):
        self.ids = (sysid, compid)
        self.light = light                # frames.parse's makers for messages kept light
        self.stream: Any = None           # a socket, or a pyserial port
        self.mav = new_parser(sysid, compid)
        self.bad_bytes = 0

    def _open(self):
        raise NotImplementedError

    def _failed(self, exc: OSError) -> None:
        """An attempt to connect failed with ``exc``."""

    def connect(self, timeout_s: float) -> bool:
        """Try to connect until timeout_s (0: one attempt); True when connected."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                stream = self._open()
            except OSError as exc:
                self._failed(exc)
                if time.monotonic() >= deadline:
                    return False
                time.sleep(self.retry_s)
                continue
            self.attach(stream)
            return True

    def attach(self, stream) -> None:
        """Take ``stream`` as the connection, with a fresh parser."""
        self.stream = stream
        self.mav = new_parser(*self.ids)

    @property
    def connected(self) -> bool:
        return self.stream is not None

    def fileno(self) -> int:
        return self.stream.fileno() if self.stream is not None else -1

    def detach(self) -> None:
        """Close the connection (a subclass's ``close`` may hold more, such as a listener)."""
        if self.stream is not None:
            try:
                self.stream.close()
            except OSError:
                pass
        self.stream = None

    def close(self) -> None:
        self.detach()

    def messages(self, data: bytes) -> list:
        """The good messages in ``data``; the bytes that did not parse are counted."""
        good, bad = parse(self.mav, data, self.light)
        self.bad_bytes += bad
        return good

    def recv_messages(self) -> list | None:
        """A socket's messages from what it holds now; None (and closed) at EOF or an error."""
        try:
            data = self.stream.recv(READ_CHUNK) if self.stream is not None else b""
        except OSError:
            data = b""
        if not data:
            self.detach()
            return None
        return self.messages(data)

    def sendall(self, data: bytes) -> bool:
        """Write to a socket; False (and closed) if it has gone."""
        if self.stream is None:
            return False
        try:
            self.stream.sendall(data)
            return True
        except OSError:
            self.detach()
            return False
