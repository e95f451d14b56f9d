"""Scenario sensor faults (issue 11) applied to the simulated sensors' samples.

``SensorFaults.apply(samples)`` takes what ``SensorSuite.sample`` produced at one physics step
and returns what the sensors report under the faults active at the samples' own times: pure
(no clock), so a run stays deterministic. The sensors themselves fire and draw their noise as
without faults: a fault that ends leaves every noise stream where it would have been.

- ``sensor_dropout``: no samples of that sensor. The IMU sample stays (HIL_SENSOR is the tick
  marker) but ``fresh=False`` with zero gyro and accel; the compass: ``mag_gauss`` None.
- ``sensor_freeze``: the sensor's last reported values before the freeze, with new times.
- ``sensor_bias``: imu: ``value`` deg/s on gyro z; compass: ``value`` deg more heading (the
  body-frame horizontal field turned by -value); depth: ``value`` m (pressure and depth
  alike); dvl: ``value`` m/s on surge of both tracks; usbl, gps: ``value`` m north.
- ``dvl_bottom_lock_loss``: no bottom-track samples (the water track goes on).
The DVL's range to the bottom goes with its bottom track (dvl dropout, bottom lock loss).
"""
from __future__ import annotations

import dataclasses
import math

from autopilot.messages import (DepthSample, DvlVelocity, ImuSample, PositionFix, PressureSample,
                                RangeSample)

KINDS = ("sensor_dropout", "sensor_freeze", "sensor_bias", "dvl_bottom_lock_loss")
ZERO3 = (0.0, 0.0, 0.0)


class SensorFaults:
    """The scenario's sensor faults; ``rho_g`` (Pa per m) turns a depth bias into pressure."""

    def __init__(self, faults, rho_g_pa_per_m: float):
        self.faults = tuple(f for f in faults if f.kind in KINDS)
        self.rho_g = rho_g_pa_per_m
        self.held: dict[str, tuple] = {}      # channel -> its last reported values

    def __bool__(self) -> bool:
        return bool(self.faults)

    def _active(self, kind: str, sensor: str, t: float) -> list:
        return [f for f in self.faults if f.kind == kind and f.sensor == sensor and f.active(t)]

    def _bias(self, sensor: str, t: float) -> float:
        return sum(f.value for f in self._active("sensor_bias", sensor, t))

    def _report(self, channel: str, sensor: str, t: float, values: tuple) -> tuple:
        """``values`` as reported (and held for a later freeze), or the held ones while
        ``sensor`` is frozen."""
        held = self.held.get(channel)
        if held is not None and self._active("sensor_freeze", sensor, t):
            return held
        self.held[channel] = values
        return values

    def _gone(self, sensor: str, t: float) -> bool:
        return bool(self._active("sensor_dropout", sensor, t))

    def apply(self, samples: list) -> list:
        out = []
        for s in samples:
            s = self._one(s)
            if s is not None:
                out.append(s)
        return out

    def _one(self, s):
        if isinstance(s, ImuSample):
            return self._imu(s)
        if isinstance(s, (PressureSample, DepthSample)):
            return self._depth(s)
        if isinstance(s, DvlVelocity):
            return self._dvl(s)
        if isinstance(s, PositionFix):
            return self._fix(s)
        if isinstance(s, RangeSample):
            return None if self._no_bottom(s.time_s) else s
        return s

    def _no_bottom(self, t: float) -> bool:
        """No bottom track at ``t``: the DVL is out, or has lost bottom lock."""
        return self._gone("dvl", t) or any(
            f.kind == "dvl_bottom_lock_loss" and f.active(t) for f in self.faults)

    def _imu(self, s: ImuSample) -> ImuSample:
        t = s.time_s
        mag = s.mag_gauss
        if mag is not None:
            mag = None if self._gone("compass", t) else self._report(
                "compass", "compass", t, _turned(mag, self._bias("compass", t)))
        if self._gone("imu", t):
            return ImuSample(t, ZERO3, ZERO3, mag, fresh=False)
        gx, gy, gz = s.gyro_radps
        gyro = (gx, gy, gz + math.radians(self._bias("imu", t)))
        gyro, accel = self._report("imu", "imu", t, (gyro, s.accel_mps2))
        return ImuSample(t, gyro, accel, mag)

    def _depth(self, s):
        t = s.time_s
        if self._gone("depth", t):
            return None
        bias_m = self._bias("depth", t)
        if isinstance(s, PressureSample):
            p_pa, temp_c = self._report("pressure", "depth", t, (
                s.abs_pressure_pa + bias_m * self.rho_g, s.temperature_c))
            return PressureSample(t, p_pa, temp_c)
        (depth_m,) = self._report("depth", "depth", t, (s.depth_m + bias_m,))
        return DepthSample(t, depth_m)

    def _dvl(self, s: DvlVelocity):
        t = s.time_s
        if self._no_bottom(t) if s.bottom_track else self._gone("dvl", t):
            return None
        u, v, w = s.velocity_mps
        channel = "dvl_bottom" if s.bottom_track else "dvl_water"
        (velocity,) = self._report(channel, "dvl", t, ((u + self._bias("dvl", t), v, w),))
        return dataclasses.replace(s, velocity_mps=velocity)

    def _fix(self, s: PositionFix):
        t = s.time_s
        if self._gone(s.source, t):
            return None
        north_m, east_m = self._report(s.source, s.source, t,
                                       (s.north_m + self._bias(s.source, t), s.east_m))
        return dataclasses.replace(s, north_m=north_m, east_m=east_m)


def _turned(mag: tuple, heading_deg: float) -> tuple:
    """The body-frame field turned by -heading_deg about z: heading atan2(-m_y, m_x) reads
    heading_deg more (the field in the body frame turns against the vehicle)."""
    if heading_deg == 0.0:
        return mag
    c, s = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    mx, my, mz = mag
    return (c * mx + s * my, -s * mx + c * my, mz)
