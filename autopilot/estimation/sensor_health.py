"""Sensor health ahead of the estimator (issue 11): which sensors deliver, which stopped, which
repeat themselves; what is lost or frozen is kept out of the filter. Pure: time only from the
samples, no I/O.

Per sensor (``SENSORS``): the IMU (gyro and accelerometer), the compass (the magnetometer inside
the IMU sample), depth, the DVL's bottom and water tracks, GPS and USBL fixes, and the
rangefinder (the DVL's range to the bottom: reported to ground stations, not fused). Its state:

- ``absent``: never delivered (not fitted, or not yet);
- ``ok``;
- ``lost``: nothing for ``max(LOST_MIN_S, LOST_PERIODS x`` its usual interval``)``, the interval
  being the median of its last intervals, so that a 1 Hz fix and a 200 Hz IMU are judged each
  on its own rate (ArduPilot's drivers flag a sensor unhealthy after a fixed silence; here the
  rates come from the sensor board, not from a parameter);
- ``frozen``: the same values, bit for bit, ``FREEZE_SAMPLES`` times over ``FREEZE_S`` or more.
  A noisy sensor never repeats itself, an exact (simulated) one at rest does: the check runs
  only for a sensor whose first ``NOISY_AFTER`` samples all differed from the one before.

A lost IMU is replaced by its last reading (the filter holds the last input anyway); a frozen
IMU is passed on (nothing better is known); a lost or frozen compass is stripped from the IMU
sample; the other sensors' samples are dropped while lost or frozen.
"""
from __future__ import annotations

import dataclasses
from collections import deque
from typing import Final

from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix, RangeSample

SENSORS = ("imu", "compass", "depth", "dvl_bottom", "dvl_water", "gps", "usbl", "rangefinder")
LOST_MIN_S: Final = 0.5
LOST_PERIODS: Final = 5.0
FREEZE_SAMPLES: Final = 10
FREEZE_S: Final = 0.5
NOISY_AFTER: Final = 10
_INTERVALS: Final = 8


def _median(values: deque) -> float:
    """statistics.median's value (the mean of the middle two for an even count), in a form
    mypyc compiles to native code: it runs for every sample of every sensor."""
    ordered = sorted(values)
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else (ordered[mid - 1] + ordered[mid]) / 2


class _Track:
    """One sensor's arrivals and repeats."""

    def __init__(self) -> None:
        self.last_s: float | None = None
        self.intervals: deque = deque(maxlen=_INTERVALS)
        self._lost_after_s = LOST_MIN_S
        self._stale = False            # intervals changed since _lost_after_s was computed
        self.values: tuple | None = None
        self.repeats = 0
        self.repeat_since_s = 0.0
        self.distinct = 0              # consecutive samples that differed, from the first one
        self.noisy = False

    def seen(self, t: float, values: tuple) -> None:
        if self.last_s is not None and t > self.last_s:
            self.intervals.append(t - self.last_s)
            self._stale = True
        self.last_s = t
        if values == self.values:
            if self.repeats == 0:
                self.repeat_since_s = t
            self.repeats += 1
            self.distinct = -1 if not self.noisy else self.distinct
        else:
            self.repeats = 0
            if self.distinct >= 0:
                self.distinct += 1
                self.noisy = self.noisy or self.distinct >= NOISY_AFTER
        self.values = values

    def lost_after_s(self) -> float:
        """Silence that makes the sensor lost: LOST_PERIODS of its median interval, at least
        LOST_MIN_S (computed when asked: most ticks' gaps are below LOST_MIN_S)."""
        if self._stale:
            self._lost_after_s = max(LOST_MIN_S, LOST_PERIODS * _median(self.intervals))
            self._stale = False
        return self._lost_after_s

    def state(self, t: float) -> str:
        if self.last_s is None:
            return "absent"
        gap = t - self.last_s
        if gap > LOST_MIN_S and gap > self.lost_after_s():
            return "lost"
        if (self.noisy and self.repeats >= FREEZE_SAMPLES
                and self.last_s - self.repeat_since_s >= FREEZE_S):
            return "frozen"
        return "ok"


def sensor_of(sample) -> str | None:
    """The SENSORS name a sample comes from (None: not screened)."""
    if isinstance(sample, DepthSample):
        return "depth"
    if isinstance(sample, DvlVelocity):
        return "dvl_bottom" if sample.bottom_track else "dvl_water"
    if isinstance(sample, PositionFix):
        return "usbl" if sample.source == "usbl" else "gps"
    if isinstance(sample, RangeSample):
        return "rangefinder"
    return None


def _values(sample) -> tuple:
    if isinstance(sample, DepthSample):
        return (sample.depth_m,)
    if isinstance(sample, DvlVelocity):
        return tuple(sample.velocity_mps)
    if isinstance(sample, RangeSample):
        return (sample.distance_m,)
    return (sample.north_m, sample.east_m)


class SensorHealth:
    """``screen`` each tick's samples; ``states`` says how each sensor is."""

    def __init__(self) -> None:
        self._tracks = {name: _Track() for name in SENSORS}
        self._last_imu: ImuSample | None = None
        self.time_s = 0.0

    def screen(self, imu: ImuSample, pending: list) -> tuple[ImuSample, list]:
        """The IMU sample to predict with and the measurements fit to fuse."""
        self.time_s = t = imu.time_s
        tracks = self._tracks
        if imu.fresh:
            tracks["imu"].seen(t, tuple(imu.gyro_radps) + tuple(imu.accel_mps2))
            self._last_imu = imu
        elif self._last_imu is not None:
            last = self._last_imu
            imu = ImuSample(t, last.gyro_radps, last.accel_mps2, imu.mag_gauss)
        if imu.mag_gauss is not None:
            tracks["compass"].seen(t, tuple(imu.mag_gauss))
            if tracks["compass"].state(t) != "ok":
                imu = dataclasses.replace(imu, mag_gauss=None)
        kept = []
        for sample in pending:
            name = sensor_of(sample)
            if name is None:
                kept.append(sample)
                continue
            track = tracks[name]
            track.seen(sample.time_s, _values(sample))
            if track.state(t) == "ok":
                kept.append(sample)
        return imu, kept

    def states(self) -> dict[str, str]:
        """Each sensor's state at the last screened tick."""
        t = self.time_s
        return {name: track.state(t) for name, track in self._tracks.items()}
