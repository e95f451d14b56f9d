"""The autopilot's end of the lockstep link: a MAVLink 2 TCP client to the SITL (127.0.0.1:4560).

Raw socket + pymavlink's bare codec: mavutil's ``tcp:`` client spins on EOF and its
auto-reconnect blocks; the runtime wants a socket it can select() on beside the GCS links.
"""
from __future__ import annotations

import socket

from autopilot.protocol.sitl_link import TICK_MESSAGES, encode_actuators
from autopilot.protocol.transport import MavlinkStream, local_address

AUTOPILOT_SYSID, AUTOPILOT_COMPID = 1, 1


class SimLink(MavlinkStream):
    """``local``: connect to the SITL's Unix-domain name for ``port`` (``local_address``: the
    SITL on this machine) rather than to TCP ``host:port``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 4560, local: bool = False):
        super().__init__(AUTOPILOT_SYSID, AUTOPILOT_COMPID, TICK_MESSAGES)
        self.addr = (host, port)
        self.local = local

    @property
    def where(self) -> str:
        return f"SITL @{local_address(self.addr[1])[1:]}" if self.local else \
            f"SITL {self.addr[0]}:{self.addr[1]}"

    def _open(self) -> socket.socket:
        if self.local:
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.connect(local_address(self.addr[1]))
            except OSError:
                sock.close()
                raise
            return sock
        sock = socket.create_connection(self.addr, timeout=1.0)
        if sock.getsockname() == sock.getpeername():
            # TCP self-connect: retrying a closed port in the ephemeral range can
            # pick that very port as the source and connect the socket to itself
            sock.close()
            raise ConnectionRefusedError("connected to itself")
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(None)
        return sock

    def read(self) -> list | None:
        """Messages from what the socket has now; None when the SITL has gone."""
        return self.recv_messages()

    def send_actuators(self, time_usec: int, controls, mode: int, flags: int) -> None:
        if self.stream is None:
            return
        self.sendall(encode_actuators(self.mav, time_usec, controls, mode, flags))
