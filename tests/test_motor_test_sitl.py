"""The motor test in a full ``rov-sitl`` run, as QGroundControl's Sub Motors page drives it: arm,
stream MAV_CMD_DO_MOTOR_TEST at 10 Hz for one thruster after the other, stop. The SITL's own
thruster log (sitl.npz cmd columns) shows each of the six thrusters of the vectored6 frame at
its command, alone, for the time it was streamed, then nothing; the keep-alive's timeout
disarms. On the HIL path and on the CAN and serial thruster buses."""
from __future__ import annotations

import time

import numpy as np
import pytest

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from pymavlink import mavutil

from test_gcs_interop import _stop
from tests.sitl_helpers import free_udp_port
from test_sitl_processes import npz_data

import subprocess
import sys

C = mavutil.mavlink
N = 6
STREAM_S = 1.0
PWM = [1600 + 50 * k if k % 2 == 0 else 1400 - 50 * k for k in range(N)]
WANT = [(p - 1500) / 400.0 for p in PWM]
TOL = 2.0 / 8191                 # CAN RawCommand's resolution, twice


class Gcs:
    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190)
        self.texts: list[str] = []
        self.last_beat = 0.0

    def pump(self, seconds: float = 0.0) -> None:
        end = time.monotonic() + seconds
        while True:
            now = time.monotonic()
            if now - self.last_beat > 0.5:
                self.last_beat = now
                self.conn.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            m = self.conn.recv_match(blocking=True, timeout=0.02)
            if m is not None and m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
            if time.monotonic() >= end:
                return

    def until(self, what: str, done, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not done():
            assert time.monotonic() < deadline, f"no {what}: {self.texts}"
            self.pump(0.1)

    def armed(self) -> bool:
        hb = self.conn.messages.get("HEARTBEAT")
        return hb is not None and bool(hb.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED)

    def motor_test(self, motor: int, pwm: float) -> None:
        self.conn.mav.command_long_send(1, 1, C.MAV_CMD_DO_MOTOR_TEST, 0, motor,
                                        C.MOTOR_TEST_THROTTLE_PWM, pwm, 1.0, 0,
                                        C.MOTOR_TEST_ORDER_BOARD, 0)


def _fly_the_test(gcs: Gcs) -> None:
    gcs.until("HEARTBEAT", lambda: "HEARTBEAT" in gcs.conn.messages)
    def arm():
        gcs.conn.mav.command_long_send(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                       0, 0)
        gcs.pump(0.3)
        return gcs.armed()
    gcs.until("armed", arm)
    for k in range(N):
        end = time.monotonic() + STREAM_S
        while time.monotonic() < end:
            gcs.motor_test(k, PWM[k])
            gcs.pump(0.1)
        gcs.motor_test(k, 1500)                   # back to neutral before the next
        gcs.pump(0.1)
    gcs.until("the keep-alive timeout", lambda: "Motor test timed out!" in gcs.texts)
    gcs.until("disarmed", lambda: not gcs.armed())


@pytest.mark.parametrize("thrusters", ["hil", "can", "serial"])
def test_each_thruster_spins_at_its_command_then_stops(tmp_path, thrusters):
    port = free_udp_port()
    gcs = Gcs(port)
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--speedup", "1", "--duration", "40", "--thrusters", thrusters,
                             "--log", str(tmp_path), "--gcs-peer", f"127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        _fly_the_test(gcs)
    finally:
        _stop(proc)
        gcs.conn.close()
    data, columns = npz_data(tmp_path / "sitl.npz")
    cmd = np.column_stack([data[:, columns.index(f"cmd{k}")] for k in range(N)])
    t = data[:, columns.index("t")]
    starts = []
    for k in range(N):
        on = np.abs(cmd[:, k] - WANT[k]) < TOL
        rows = np.flatnonzero(on)
        assert rows.size, f"thruster {k} never at {WANT[k]}"
        span = t[rows[-1]] - t[rows[0]]
        # paced at --speedup 1 the sensor time runs at most as fast as the wall clock (slower on
        # a loaded machine): at most the streamed second and the keep-alive, and some ticks
        assert rows.size >= 20 and span <= STREAM_S + 0.8, (k, rows.size, span)
        assert np.all(on[rows[0]:rows[-1] + 1]), f"thruster {k} left its command mid-test"
        others = np.delete(cmd[rows[0]:rows[-1] + 1], k, axis=1)
        assert np.all(np.abs(others) < TOL), f"another thruster moved while {k} was tested"
        starts.append(rows[0])
    assert starts == sorted(starts)
    assert np.all(np.abs(cmd[:starts[0]]) < TOL)                  # nothing before
    last = max(np.flatnonzero(np.any(np.abs(cmd) >= TOL, axis=1)))
    assert np.all(np.abs(cmd[last + 1:]) < TOL) and last + 1 < len(t)   # and nothing after
