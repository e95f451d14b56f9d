"""A ground station flying a full ``rov-sitl`` run as QGroundControl or MAVProxy does, for the
ArduSub command-set tests (tests/test_sub_pilot_sitl.py, tests/test_sub_commands_sitl.py): a
pymavlink GCS on UDP 127.0.0.1, system id 255 (SYSID_MYGCS), a heartbeat at 2 Hz and the
pilot's input (RC_CHANNELS_OVERRIDE or MANUAL_CONTROL) streamed at 10 Hz, every message's
vehicle time (time_boot_ms) kept so the checks run on the vehicle's clock, not the wall's."""
from __future__ import annotations

import math
import subprocess
import sys
import time
from dataclasses import dataclass

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from pymavlink import mavutil

from test_gcs_interop import _stop
from tests.sitl_helpers import free_udp_port

C = mavutil.mavlink
U = 65535
ALT_HOLD, STABILIZE, AUTO, GUIDED, SURFACE, POSHOLD, MANUAL = 2, 0, 3, 4, 9, 16, 19


@dataclass
class Sample:
    t: float              # vehicle time (s)
    depth: float          # m, down positive
    yaw_deg: float
    target_depth: float   # depth less NAV_CONTROLLER_OUTPUT's alt_error (the depth target)
    nav_bearing_deg: float
    groundspeed: float
    north: float
    east: float
    mode: int


class SubGcs:
    def __init__(self, speedup: float = 3, duration_s: float = 200, extra=()):
        port = free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sitl.launcher", "--scenario", "default", "--speedup",
             str(speedup), "--duration", str(duration_s), "--gcs-peer", f"127.0.0.1:{port}",
             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True)
        self.texts: list[str] = []
        self.acks: list = []
        self.samples: list[Sample] = []
        self.t = 0.0
        self.stick = None          # a callable sending this moment's pilot input, or None
        self._beat = self._sent = 0.0
        self._last = {}
        self.mission: list = []    # (lat degE7, lon degE7, alt m, command, (p1..p4)) per seq
        self.mission_ack = None
        self.pressure2: list = []

    def close(self) -> None:
        _stop(self.proc)
        self.conn.close()

    # ------------------------------------------------------------------ the link
    def pump(self, wall_s: float = 0.0) -> None:
        end = time.monotonic() + wall_s
        while True:
            now = time.monotonic()
            if now - self._beat > 0.5:
                self._beat = now
                self.conn.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.stick is not None and now - self._sent > 0.1:
                self._sent = now
                self.stick()
            m = self.conn.recv_match(blocking=True, timeout=0.02)
            if m is not None:
                self._take(m)
            if time.monotonic() >= end:
                return

    def _take(self, m) -> None:
        kind = m.get_type()
        self._last[kind] = m
        if kind == "STATUSTEXT":
            self.texts.append(m.text)
        elif kind == "COMMAND_ACK":
            self.acks.append(m)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and self.mission:
            x, y, z, command, p = self.mission[m.seq]
            self.conn.mav.mission_item_int_send(
                1, 1, m.seq, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1, *p, x, y, z,
                C.MAV_MISSION_TYPE_MISSION)
        elif kind == "SCALED_PRESSURE2":
            self.pressure2.append(m)
        elif kind == "MISSION_ACK":
            self.mission_ack = m.type
        if hasattr(m, "time_boot_ms"):
            self.t = m.time_boot_ms / 1000.0
        if kind == "LOCAL_POSITION_NED" and all(
                k in self._last for k in ("ATTITUDE", "NAV_CONTROLLER_OUTPUT", "VFR_HUD",
                                          "HEARTBEAT")):
            nav = self._last["NAV_CONTROLLER_OUTPUT"]
            self.samples.append(Sample(
                self.t, m.z, math.degrees(self._last["ATTITUDE"].yaw) % 360.0,
                m.z - nav.alt_error, nav.nav_bearing % 360.0, math.hypot(m.vx, m.vy), m.x, m.y,
                self._last["HEARTBEAT"].custom_mode))

    def until(self, what: str, done, wall_timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + wall_timeout_s
        while not done():
            assert time.monotonic() < deadline, f"no {what}: {self.texts[-10:]}"
            self.pump(0.05)

    def run_for(self, vehicle_s: float, wall_timeout_s: float = 60.0) -> list[Sample]:
        """Pump for ``vehicle_s`` of vehicle time; the samples taken meanwhile."""
        start, first = self.t, len(self.samples)
        self.until(f"{vehicle_s} s of vehicle time", lambda: self.t - start >= vehicle_s,
                   wall_timeout_s)
        return self.samples[first:]

    def reach(self, north: float, east: float, depth: float, vehicle_s: float = 40.0) -> None:
        """Pump until the position is within 1 m and the depth within 0.3 m of the target
        (the vehicle drifts in the current while it is disarmed: the trip's length varies)."""
        def there():
            s = self.samples[-1]
            return math.hypot(s.north - north, s.east - east) < 0.5 and abs(s.depth - depth) < 0.15
        start = self.t
        while not there():
            assert self.t - start < vehicle_s, f"{(north, east, depth)} not reached: " \
                f"{self.samples[-1]}"
            self.run_for(0.5)

    # ------------------------------------------------------------------ vehicle state
    @property
    def armed(self) -> bool:
        hb = self._last.get("HEARTBEAT")
        return hb is not None and bool(hb.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> int | None:
        hb = self._last.get("HEARTBEAT")
        return None if hb is None else hb.custom_mode

    def ack(self, command: int, since: int = 0):
        return next((a for a in self.acks[since:] if a.command == command), None)

    def command(self, command: int, *params, use_int: bool = False, frame=None):
        """COMMAND_LONG (or COMMAND_INT: params 5, 6 as degE7 ints); the ACK's result."""
        p = list(params) + [0.0] * (7 - len(params))
        n = len(self.acks)
        if use_int:
            self.conn.mav.command_int_send(
                1, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if frame is None else frame,
                command, 0, 0, *p[:4], int(round(p[4])), int(round(p[5])), p[6])
        else:
            self.conn.mav.command_long_send(1, 1, command, 0, *p)
        self.until(f"COMMAND_ACK {command}", lambda: self.ack(command, n) is not None)
        return self.ack(command, n).result

    def connect_and_arm(self, mode: int) -> None:
        self.until("HEARTBEAT", lambda: self.mode is not None and self.samples, 60.0)
        self.set_mode(mode)

        def arm():
            self.conn.mav.command_long_send(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0,
                                            0, 0, 0, 0)
            self.pump(0.3)
            return self.armed
        self.until("armed", arm)

    def set_mode(self, mode: int) -> None:
        def go():
            self.conn.mav.command_long_send(1, 1, C.MAV_CMD_DO_SET_MODE, 0,
                                            C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, 0, 0, 0,
                                            0, 0)
            self.pump(0.3)
            return self.mode == mode
        self.until(f"mode {mode}", go)

    def upload(self, items: list) -> None:
        """The mission protocol's upload, answering the vehicle's requests from ``_take``."""
        self.mission, self.mission_ack = items, None
        self.conn.mav.mission_count_send(1, 1, len(items), C.MAV_MISSION_TYPE_MISSION)
        self.until("MISSION_ACK", lambda: self.mission_ack is not None)
        assert self.mission_ack == C.MAV_MISSION_ACCEPTED

    # ------------------------------------------------------------------ the pilot
    def rc(self, thr=1500, yaw=1500, fwd=1500, lat=1500) -> None:
        """Stream RC_CHANNELS_OVERRIDE (MAVProxy's ``rc``): 1 pitch, 2 roll neutral."""
        self.stick = lambda: self.conn.mav.rc_channels_override_send(
            1, 1, 1500, 1500, thr, yaw, fwd, lat, U, U)

    def manual(self, x=0, y=0, z=500, r=0) -> None:
        """Stream MANUAL_CONTROL (QGroundControl's joystick)."""
        self.stick = lambda: self.conn.mav.manual_control_send(1, x, y, z, r, 0)


def wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0
