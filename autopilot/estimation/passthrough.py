"""Pass-through "estimator" for ideal sensors (``sensors: ideal``: every measurement is exact).

Same API as the EKF: position from the PositionFix, depth from the DepthSample, psi from the
magnetometer (atan2(-m_y, m_x)), r from the gyro, nu[0:3] from the bottom track and
nu_r[0:3] from the water track, as they are; the current is J(psi) (nu - nu_r) horizontally.
Until the first water-track sample nu_r follows nu (no current seen), and until the first
bottom-track sample nu follows nu_r. Sigmas are 0. Time, stale samples and NaN rejection
behave as in the EKF: a sample older than the current time is taken at the current time, a
sample with a NaN or inf is rejected (``rejected``) and changes nothing.
"""
from __future__ import annotations

import math

from autopilot.messages import DepthSample, DvlVelocity, Estimate, ImuSample, PositionFix, \
    VehicleState
from autopilot.model import ssa

_PI = math.pi
_isfinite = math.isfinite


class PassThrough:
    def __init__(self) -> None:
        self.reset()

    @classmethod
    def from_config(cls, name_or_path: str = "default") -> "PassThrough":
        """No settings: the name is accepted for symmetry with ``Estimator.from_config``."""
        return cls()

    def reset(self, time_s: float | None = None) -> None:
        self._t = time_s
        self._x = self._y = self._z = self._psi = self._r = 0.0
        self._nu = (0.0, 0.0, 0.0)
        self._nu_r = (0.0, 0.0, 0.0)
        self._have_bottom = False
        self._have_water = False
        self._have_position = False
        self.rejected = 0
        self.outliers = 0
        self.stale = 0

    @property
    def time_s(self) -> float | None:
        return self._t

    def _advance(self, t: float) -> None:
        if self._t is None or t > self._t:
            self._t = t
        elif t < self._t:
            self.stale += 1

    def predict(self, imu: ImuSample) -> None:
        g = imu.gyro_radps
        a = imu.accel_mps2
        m = imu.mag_gauss
        total = imu.time_s + g[0] + g[1] + g[2] + a[0] + a[1] + a[2]
        if m is not None:
            total += m[0] + m[1] + m[2]
        if not _isfinite(total) or (m is not None and m[0] == 0.0 and m[1] == 0.0):
            self.rejected += 1
            return
        self._advance(imu.time_s)
        self._r = g[2]
        if m is not None:
            psi = math.atan2(-m[1], m[0])
            self._psi = psi if -_PI <= psi < _PI else ssa(psi)   # in range: as is (the EKF's)

    def update_depth(self, s: DepthSample) -> None:
        if not _isfinite(s.time_s + s.depth_m):
            self.rejected += 1
            return
        self._advance(s.time_s)
        self._z = s.depth_m

    def update_position(self, s: PositionFix) -> None:
        if not _isfinite(s.time_s + s.north_m + s.east_m + s.sigma_m):
            self.rejected += 1
            return
        self._advance(s.time_s)
        self._x = s.north_m
        self._y = s.east_m
        self._have_position = True

    def update_dvl(self, s: DvlVelocity) -> None:
        v = s.velocity_mps
        if not _isfinite(s.time_s + v[0] + v[1] + v[2] + s.sigma_mps):
            self.rejected += 1
            return
        self._advance(s.time_s)
        vel = (float(v[0]), float(v[1]), float(v[2]))
        if s.bottom_track:
            self._nu = vel
            self._have_bottom = True
        else:
            self._nu_r = vel
            self._have_water = True

    def estimate(self) -> Estimate:
        r = self._r
        nu3 = self._nu if self._have_bottom else self._nu_r
        nr3 = self._nu_r if self._have_water else nu3
        du = nu3[0] - nr3[0]
        dv = nu3[1] - nr3[1]
        c = math.cos(self._psi)
        s = math.sin(self._psi)
        return Estimate(
            time_s=self._t if self._t is not None else 0.0,
            state=VehicleState(eta=(self._x, self._y, self._z, self._psi),
                               nu=(nu3[0], nu3[1], nu3[2], r),
                               nu_r=(nr3[0], nr3[1], nr3[2], r)),
            current_ned=(c * du - s * dv, s * du + c * dv, 0.0),
            position_sigma_m=0.0,
            heading_sigma_rad=0.0,
            position_valid=self._have_position,
        )
