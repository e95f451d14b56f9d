"""The autopilot's ground-station transport: MAVLink 2 over UDP to 127.0.0.1:14550
(QGroundControl) and :14540 (APIs), answering whoever speaks to it, with a .tlog of both
directions. What is said over it lives in the protocol modules beside this one.
"""
from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

from autopilot.protocol.mavlink_dialect import mavlink


DEFAULT_PEERS = (("127.0.0.1", 14550), ("127.0.0.1", 14540))


def addressed_to(msg, sysid: int, compid: int) -> bool:
    """Is ``msg`` for component ``compid`` of system ``sysid``? (mavlink.io "Routing":
    target_system ours or 0, broadcast, and target_component ours or 0.) A target field the
    message does not have counts as 0: SET_MODE has no target_component."""
    return (getattr(msg, "target_system", 0) in (0, sysid)
            and getattr(msg, "target_component", 0) in (0, compid))


class TlogWriter:
    """MAVLink telemetry log: each record an 8-byte big-endian microsecond time + the packet."""

    def __init__(self, path: Path):
        self.file = open(path, "wb")

    def write(self, time_us: int, packet: bytes) -> None:
        self.file.write(struct.pack(">Q", time_us) + packet)

    def close(self) -> None:
        self.file.close()


class GcsLink:
    def __init__(self, peers=DEFAULT_PEERS, tlog: Path | None = None, sysid: int = 1,
                 compid: int = 1, bind: tuple[str, int] = ("127.0.0.1", 0)):
        """``bind``: the local address; on the vehicle ("0.0.0.0", 14555) so that a ground
        station on the tether can also reach it first (config/pi/autopilot.yaml)."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.peers = list(peers)
        self.mav = mavlink.MAVLink(None, sysid, compid)
        self.mav.robust_parsing = True
        self.tlog = TlogWriter(tlog) if tlog is not None else None
        self.wall0_us = int(time.time() * 1e6)
        self.sim_time_s = 0.0

    def fileno(self) -> int:
        return self.sock.fileno()

    def _stamp(self) -> int:
        return self.wall0_us + int(self.sim_time_s * 1e6)

    def send(self, msg, time_s: float | None = None) -> None:
        """Send one message to every peer (and the tlog); ``time_s`` stamps the tlog record."""
        if time_s is not None:
            self.sim_time_s = time_s
        packet = msg.pack(self.mav)
        for peer in self.peers:
            try:
                self.sock.sendto(packet, peer)
            except OSError:
                pass     # nobody listening on that port: UDP, fine
        if self.tlog is not None:
            self.tlog.write(self._stamp(), packet)

    def read(self) -> list:
        """Drain the socket; a new sender becomes a peer (it is answered from now on)."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, OSError):
                return out
            if addr not in self.peers:
                self.peers.append(addr)
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA":
                    continue
                if self.tlog is not None:
                    self.tlog.write(self._stamp(), m.get_msgbuf())
                out.append(m)


    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()
        self.sock.close()
