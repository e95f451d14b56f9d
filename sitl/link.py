"""The SITL's end of the lockstep link: a MAVLink 2 TCP server on 127.0.0.1:4560 (PX4's
convention: the simulator listens, the autopilot connects), and the encoding of sensor samples.

A raw socket with pymavlink's bare codec, not ``mavutil``'s ``tcpin``: that one cannot accept
a second client after the first disconnects, and a restarted autopilot must be able to re-sync.

Message choices (docs/sitl_protocol.md):
- IMU, magnetometer, pressure: HIL_SENSOR (``fields_updated`` says which groups are fresh).
  HIL_SENSOR is the last message of a tick: the autopilot runs one iteration on it and answers
  HIL_ACTUATOR_CONTROLS echoing its ``time_usec``.
- GPS: HIL_GPS (lat/lon around the scenario's home, eph in cm as PX4 reads it).
- Acoustic (USBL) or ideal position fix: ODOMETRY, frame LOCAL_NED, position only.
- DVL bottom track: ODOMETRY frame LOCAL_FRD -> child BODY_FRD, velocity only (what ArduPilot
  accepts for a DVL); water track: ODOMETRY frame BODY_FRD -> BODY_FRD (our convention: there
  is no common message for velocity through the water).
- Ground truth: HIL_STATE_QUATERNION (for ground stations and the tlog; metrics use the SITL's
  own exact log).
"""
from __future__ import annotations

import math
import select
import socket

from autopilot.protocol.mavlink_dialect import mavlink

from autopilot.geodesy import HomeFrame  # noqa: E402
from autopilot.protocol.transport import MavlinkStream, wait_readable  # noqa: E402
from autopilot.messages import DvlVelocity, ImuSample, PositionFix  # noqa: E402

SITL_SYSID, SITL_COMPID = 1, 200
NAN = float("nan")
NAN4 = [NAN] * 4
NAN21 = [NAN] + [0.0] * 20
IMU_BITS = 0x7 | 0x38                  # accel, gyro
MAG_BITS = 0x1C0
BARO_BITS = 0x200 | 0x800 | 0x1000     # abs_pressure, pressure_alt, temperature


def _cov21(sigma: float) -> list[float]:
    """Upper-triangular 6x6 covariance with sigma^2 on x, y, z (indices 0, 6, 11)."""
    cov = [0.0] * 21
    cov[0] = cov[6] = cov[11] = sigma * sigma
    return cov


class SensorEncoder:
    """Sensor samples -> MAVLink messages, around a home position on the surface."""

    def __init__(self, mav: mavlink.MAVLink, home_lat_deg: float, home_lon_deg: float):
        self.mav = mav
        self.home = HomeFrame(home_lat_deg, home_lon_deg)

    def hil_sensor(self, imu: ImuSample, pressure_pa: float | None, depth_m: float,
                   temperature_c: float) -> bytes:
        bits = IMU_BITS
        mx = my = mz = 0.0
        if imu.mag_gauss is not None:
            bits |= MAG_BITS
            mx, my, mz = imu.mag_gauss
        abs_hpa = 0.0
        if pressure_pa is not None:
            bits |= BARO_BITS
            abs_hpa = pressure_pa / 100.0
        (ax, ay, az), (gx, gy, gz) = imu.accel_mps2, imu.gyro_radps
        msg = self.mav.hil_sensor_encode(int(round(imu.time_s * 1e6)), ax, ay, az, gx, gy, gz,
                                         mx, my, mz, abs_hpa, 0.0, -depth_m, temperature_c,
                                         bits, 0)
        return msg.pack(self.mav)

    def position(self, fix: PositionFix, depth_m: float) -> bytes:
        t_us = int(round(fix.time_s * 1e6))
        if fix.source == "gps" and fix.sigma_m > 0.0:   # an exact (ideal) fix must not be
                                                        # quantised to HIL_GPS's 1e-7 deg
            lat, lon, _ = self.home.to_geodetic(fix.north_m, fix.east_m)
            eph_cm = min(65534, max(1, int(round(fix.sigma_m * 100))))
            msg = self.mav.hil_gps_encode(t_us, 3, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                          int(round(-depth_m * 1000)), eph_cm, 65535, 65535,
                                          0, 0, 0, 65535, 10, 0, 0)
        else:
            msg = self.mav.odometry_encode(t_us, mavlink.MAV_FRAME_LOCAL_NED,
                                           mavlink.MAV_FRAME_BODY_FRD, fix.north_m, fix.east_m,
                                           NAN, NAN4, NAN, NAN, NAN, NAN, NAN, NAN,
                                           _cov21(fix.sigma_m), NAN21, 0,
                                           mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100)
        return msg.pack(self.mav)

    def dvl(self, s: DvlVelocity) -> bytes:
        frame = mavlink.MAV_FRAME_LOCAL_FRD if s.bottom_track else mavlink.MAV_FRAME_BODY_FRD
        vx, vy, vz = s.velocity_mps
        msg = self.mav.odometry_encode(int(round(s.time_s * 1e6)), frame,
                                       mavlink.MAV_FRAME_BODY_FRD, NAN, NAN, NAN, NAN4,
                                       vx, vy, vz, NAN, NAN, NAN, NAN21, _cov21(s.sigma_mps), 0,
                                       mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100)
        return msg.pack(self.mav)

    def truth(self, time_s: float, eta, nu) -> bytes:
        """HIL_STATE_QUATERNION: attitude from yaw, position around home, NED velocity."""
        x, y, z, psi = eta
        lat, lon, _ = self.home.to_geodetic(x, y)
        c, s = math.cos(psi), math.sin(psi)
        vn, ve = c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]
        q = [math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)]
        msg = self.mav.hil_state_quaternion_encode(
            int(round(time_s * 1e6)), q, 0.0, 0.0, nu[3], int(round(lat * 1e7)),
            int(round(lon * 1e7)), int(round(-z * 1000)), int(round(vn * 100)),
            int(round(ve * 100)), int(round(nu[2] * 100)), 0, 0, 0, 0, 0)
        return msg.pack(self.mav)


class LockstepServer(MavlinkStream):
    """Accepts one autopilot at a time; a new connection replaces a lost one."""

    def __init__(self, host: str = "127.0.0.1", port: int = 4560):
        super().__init__(SITL_SYSID, SITL_COMPID)
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, port))
        self.listener.listen(1)
        self.port = self.listener.getsockname()[1]
        self.connections = 0

    def accept(self, timeout_s: float | None) -> bool:
        """Wait up to timeout_s for an autopilot; True once one is connected."""
        ready, _, _ = select.select([self.listener], [], [], timeout_s)
        if not ready:
            return False
        conn, _ = self.listener.accept()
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
        self.listener.close()
