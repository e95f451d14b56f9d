"""The autopilot's end of the lockstep link: a MAVLink 2 TCP client to the SITL (127.0.0.1:4560).

Raw socket + pymavlink's bare codec: mavutil's ``tcp:`` client spins on EOF and its
auto-reconnect blocks; the runtime wants a socket it can select() on beside the GCS links.
"""
from __future__ import annotations

import select
import socket
import time

from autopilot.protocol.mavlink_dialect import mavlink

AUTOPILOT_SYSID, AUTOPILOT_COMPID = 1, 1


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


def new_parser() -> mavlink.MAVLink:
    """The autopilot's codec for a sensor link, fresh for each connection (a half message from
    before a loss must not swallow the first good one)."""
    mav = mavlink.MAVLink(None, AUTOPILOT_SYSID, AUTOPILOT_COMPID)
    mav.robust_parsing = True       # line noise becomes BAD_DATA, counted, never an exception
    return mav


def parse(mav: mavlink.MAVLink, data: bytes) -> tuple[list, int]:
    """The good messages in ``data`` and the number of bytes that did not parse."""
    msgs = mav.parse_buffer(data) or []
    good = [m for m in msgs if m.get_type() != "BAD_DATA"]
    bad = sum(len(m.get_msgbuf()) for m in msgs if m.get_type() == "BAD_DATA")
    return good, bad


class SimLink:
    def __init__(self, host: str = "127.0.0.1", port: int = 4560):
        self.addr = (host, port)
        self.sock: socket.socket | None = None
        self.mav = new_parser()
        self.bad_bytes = 0

    def connect(self, timeout_s: float) -> bool:
        """Try to connect until timeout_s (0: one attempt); True when connected."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                sock = socket.create_connection(self.addr, timeout=1.0)
                if sock.getsockname() == sock.getpeername():
                    # TCP self-connect: retrying a closed port in the ephemeral range can
                    # pick that very port as the source and connect the socket to itself
                    sock.close()
                    raise ConnectionRefusedError("connected to itself")
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                sock.settimeout(None)
                self.sock = sock
                self.mav = new_parser()
                return True
            except OSError:
                if time.monotonic() >= deadline:
                    return False
                time.sleep(0.1)

    @property
    def connected(self) -> bool:
        return self.sock is not None

    def fileno(self) -> int:
        return self.sock.fileno() if self.sock is not None else -1

    def close(self) -> None:
        if self.sock is not None:
            try:
                self.sock.close()
            except OSError:
                pass
        self.sock = None

    def read(self) -> list | None:
        """Messages from what the socket has now; None when the SITL has gone."""
        try:
            data = self.sock.recv(65536) if self.sock is not None else b""
        except OSError:
            data = b""
        if not data:
            self.close()
            return None
        good, bad = parse(self.mav, data)
        self.bad_bytes += bad
        return good

    def send_actuators(self, time_usec: int, controls, mode: int, flags: int) -> None:
        if self.sock is None:
            return
        msg = self.mav.hil_actuator_controls_encode(time_usec, controls, mode, flags)
        try:
            self.sock.sendall(msg.pack(self.mav))
        except OSError:
            self.close()
