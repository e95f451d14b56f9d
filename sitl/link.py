"""The SITL's end of the lockstep link: a MAVLink 2 TCP server on 127.0.0.1:4560 (PX4's
convention: the simulator listens, the autopilot connects). What is said over it, the encoding
of sensor samples, is autopilot/protocol/sitl_link.py.

A raw socket with pymavlink's bare codec, not ``mavutil``'s ``tcpin``: that one cannot accept
a second client after the first disconnects, and a restarted autopilot must be able to re-sync.
"""
from __future__ import annotations

import select
import socket

from autopilot.protocol.sitl_link import SITL_COMPID, SITL_SYSID, TICK_MESSAGES
from autopilot.protocol.transport import (MavlinkStream, local_address, local_listener,
                                         wait_readable)


class LockstepServer(MavlinkStream):
    """Accepts one autopilot at a time, on TCP or on the Unix-domain name beside its port
    (``local_address``: an autopilot on the same machine); a new connection replaces a lost
    one."""

    def __init__(self, host: str = "127.0.0.1", port: int = 4560):
        super().__init__(SITL_SYSID, SITL_COMPID, TICK_MESSAGES)
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, port))
        self.listener.listen(1)
        self.port = self.listener.getsockname()[1]
        self.listeners = [self.listener] + local_listener(local_address(self.port))
        self.connections = 0

    def accept(self, timeout_s: float | None) -> bool:
        """Wait up to timeout_s for an autopilot; True once one is connected."""
        ready, _, _ = select.select(self.listeners, [], [], timeout_s)
        if not ready:
            return False
        conn, _ = ready[0].accept()
        if conn.family == socket.AF_INET:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.drop()
        self.attach(conn)                  # fresh parser state
        self.connections += 1
        return True

    def drop(self) -> None:
        self.detach()

    def send(self, data: bytes) -> bool:
        return self.sendall(data)

    def receive(self, timeout_s: float, spin_s: float = 0.0, also=()) -> list | None:
        """Messages that arrived within timeout_s ([] on timeout); None if the link dropped.
        Bytes that do not parse (bad CRC, garbage) are dropped by the parser, not raised.

        ``spin_s``: poll without sleeping for that long first. A blocked process takes tens of
        microseconds to be woken, twice per lockstep tick; spinning (one core per process)
        is what lets ``--speedup max`` run at many times real time. ``also``: other files
        whose input ends the wait early (the thruster bus), returning []."""
        if self.stream is None:
            return None
        if self.stream not in wait_readable([self.stream, *also], timeout_s, spin_s):
            return []
        return self.recv_messages()

    def close(self) -> None:
        self.drop()
        for listener in self.listeners:
            listener.close()
