"""The autopilot's ground-station link: MAVLink 2 over UDP to 127.0.0.1:14550 (QGroundControl)
and :14540 (APIs), answering whoever speaks to it, with a .tlog of both directions.

ArduSub identity (DESIGN 3): HEARTBEAT type SUBMARINE, autopilot ARDUPILOTMEGA, ArduSub custom
modes. This is the issue-3 surface (heartbeat, position and attitude, the current estimate);
the parameter, command and mission protocols come with the ground-station issue.
"""
from __future__ import annotations

import math
import os
import socket
import struct
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from autopilot.geodesy import HomeFrame  # noqa: E402
from autopilot.messages import Estimate  # noqa: E402

MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
CUSTOM_MODE_ENABLED = 1
SAFETY_ARMED = 128
SUB_MODE_AUTO = 3
DEFAULT_PEERS = (("127.0.0.1", 14550), ("127.0.0.1", 14540))


class TlogWriter:
    """MAVLink telemetry log: each record an 8-byte big-endian microsecond time + the packet."""

    def __init__(self, path: Path):
        self.file = open(path, "wb")

    def write(self, time_us: int, packet: bytes) -> None:
        self.file.write(struct.pack(">Q", time_us) + packet)

    def close(self) -> None:
        self.file.close()


class GcsLink:
    def __init__(self, peers=DEFAULT_PEERS, tlog: Path | None = None, home=(0.0, 0.0)):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.peers = list(peers)
        self.mav = mavlink.MAVLink(None, 1, 1)
        self.mav.robust_parsing = True
        self.tlog = TlogWriter(tlog) if tlog is not None else None
        self.home = HomeFrame(home[0], home[1])
        self.wall0_us = int(time.time() * 1e6)
        self.sim_time_s = 0.0
        self.next_heartbeat = 0.0
        self.next_telemetry = 0.0
        self.telemetry_period_s = 0.1
        self.received = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def _stamp(self) -> int:
        return self.wall0_us + int(self.sim_time_s * 1e6)

    def _send(self, msg) -> None:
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
                self.received += 1
                if self.tlog is not None:
                    self.tlog.write(self._stamp(), m.get_msgbuf())
                out.append(m)

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self._send(self.mav.statustext_encode(severity, text.encode()[:50]))

    def service(self, time_s: float, est: Estimate | None, armed: bool,
                current_estimate=None) -> None:
        """Periodic messages on the sim clock: HEARTBEAT at 1 Hz, telemetry at 10 Hz."""
        self.sim_time_s = time_s
        if time_s >= self.next_heartbeat:
            self.next_heartbeat = time_s + 1.0
            base = CUSTOM_MODE_ENABLED | (SAFETY_ARMED if armed else 0)
            status = mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
            self._send(self.mav.heartbeat_encode(MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                 base, SUB_MODE_AUTO, status))
            if current_estimate is not None:
                vn, ve = current_estimate[0], current_estimate[1]
                boot_ms = int(time_s * 1e3)
                self._send(self.mav.named_value_float_encode(boot_ms, b"CUR_SPD",
                                                             math.hypot(vn, ve)))
                self._send(self.mav.named_value_float_encode(
                    boot_ms, b"CUR_DIR", math.degrees(math.atan2(ve, vn)) % 360.0))
        if est is not None and time_s >= self.next_telemetry:
            self.next_telemetry = time_s + self.telemetry_period_s
            self._telemetry(time_s, est)

    def _telemetry(self, time_s: float, est: Estimate) -> None:
        (x, y, z, psi), nu = est.state.eta, est.state.nu
        boot_ms = int(time_s * 1e3)
        c, s = math.cos(psi), math.sin(psi)
        vn, ve = c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]
        self._send(self.mav.attitude_encode(boot_ms, 0.0, 0.0, psi, 0.0, 0.0, nu[3]))
        self._send(self.mav.local_position_ned_encode(boot_ms, x, y, z, vn, ve, nu[2]))
        lat, lon, _ = self.home.to_geodetic(x, y)
        heading_cdeg = int(round(math.degrees(psi) % 360.0 * 100)) % 36000
        self._send(self.mav.global_position_int_encode(
            boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(-z * 1000)),
            int(round(-z * 1000)), int(round(vn * 100)), int(round(ve * 100)),
            int(round(nu[2] * 100)), heading_cdeg))

    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()
        self.sock.close()
