"""Sensor input (DESIGN 4.1): MAVLink sensor messages -> typed samples.

The inverse of the SITL's encoding (docs/sitl_protocol.md). On the Pi the same samples come from
the sensor board over serial MAVLink. Anything malformed (NaN, a frame we do not know) decodes to
nothing and is counted, never raised.
"""
from __future__ import annotations

import math

from autopilot.geodesy import HomeFrame
from autopilot.hydrostatics import depth_from_pressure
from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix

MAG_BITS = 0x1C0
ABS_PRESSURE_BIT = 0x200
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_FRD = 12
MAV_FRAME_LOCAL_FRD = 20


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class SensorDecoder:
    def __init__(self, home_lat_deg: float, home_lon_deg: float):
        self.home = HomeFrame(home_lat_deg, home_lon_deg)
        self.rejected = 0

    def _reject(self) -> list:
        self.rejected += 1
        return []

    def hil_sensor(self, m) -> list:
        t = m.time_usec * 1e-6
        gyro = (m.xgyro, m.ygyro, m.zgyro)
        accel = (m.xacc, m.yacc, m.zacc)
        if not _finite(*gyro, *accel):
            return self._reject()
        mag = None
        if m.fields_updated & MAG_BITS == MAG_BITS and _finite(m.xmag, m.ymag, m.zmag):
            mag = (m.xmag, m.ymag, m.zmag)
        out: list = [ImuSample(t, gyro, accel, mag)]
        if m.fields_updated & ABS_PRESSURE_BIT:
            if _finite(m.abs_pressure) and m.abs_pressure > 0:
                out.append(DepthSample(t, depth_from_pressure(m.abs_pressure * 100.0)))
            else:
                self.rejected += 1
        return out

    def hil_gps(self, m) -> list:
        if m.fix_type < 3:
            return []
        north, east, _ = self.home.to_ned(m.lat * 1e-7, m.lon * 1e-7)
        sigma = m.eph / 100.0 if m.eph not in (0, 65535) else 2.5
        return [PositionFix(m.time_usec * 1e-6, north, east, sigma, "gps")]

    def odometry(self, m) -> list:
        t = m.time_usec * 1e-6
        if m.frame_id == MAV_FRAME_LOCAL_NED:
            sigma = math.sqrt(m.pose_covariance[0]) if _finite(m.pose_covariance[0]) else 0.1
            if not _finite(m.x, m.y):
                return self._reject()
            return [PositionFix(t, m.x, m.y, sigma, "usbl")]
        if m.frame_id in (MAV_FRAME_LOCAL_FRD, MAV_FRAME_BODY_FRD):
            if not _finite(m.vx, m.vy, m.vz) or m.quality == -1:
                return self._reject()
            cov = m.velocity_covariance[0]
            sigma = math.sqrt(cov) if _finite(cov) else 0.05
            return [DvlVelocity(t, (m.vx, m.vy, m.vz), m.frame_id == MAV_FRAME_LOCAL_FRD, sigma)]
        return self._reject()

    def decode(self, m) -> list:
        """Samples from one message (an empty list for messages that carry none)."""
        kind = m.get_type()
        if kind == "HIL_SENSOR":
            return self.hil_sensor(m)
        if kind == "HIL_GPS":
            return self.hil_gps(m)
        if kind == "ODOMETRY":
            return self.odometry(m)
        return []
