"""The paper's reference trajectories with analytic first and second derivatives.

``Helix`` is Eq. 41 (case 1); ``Comb`` is Eq. 45 as read in erratum 8.9 (case 2): dive, a
comb-shaped cruise over terrain-following depth, and a climb back to the surface. Both are
callables t -> Reference (eta_d, eta_d', eta_d'').
"""
from __future__ import annotations

import math
from typing import Final, Sequence

from autopilot.messages import Reference

_PI: Final = math.pi


class Helix:
    """x = sin(w t), y = cos(w t), z = 0.1 t, psi = w t with w = 0.05 pi (Eq. 41)."""

    def __init__(self, omega_radps: float = 0.05 * _PI, climb_mps: float = 0.1):
        self.w = omega_radps
        self.climb = climb_mps

    def __call__(self, t: float) -> Reference:
        w = self.w
        s, c = math.sin(w * t), math.cos(w * t)
        return Reference((s, c, self.climb * t, w * t),
                         (w * c, -w * s, self.climb, w),
                         (-w * w * s, -w * w * c, 0.0, 0.0))


class Comb:
    """Eq. 45 (erratum 8.9); the final branches read ``t >=``."""

    W = 0.05 * _PI            # rad/s of the half-circle turns
    K = 0.1 * _PI             # rad/m of the terrain profile
    CLIMB_MPS = 0.35          # final ascent rate

    def __init__(self) -> None:
        self.z_offset = 6.0 - 4.0 * math.cos(self.K)   # z_d continuous at 30 s
        self.z_end = self._terrain_depth(4.0, 5.0)   # 6.951 m at t = 130 s
        self.surface_time_s = 130.0 + self.z_end / self.CLIMB_MPS   # about 149.9 s

    def _x(self, t: float) -> tuple[float, float, float]:
        w = self.W
        if t < 30.0:
            return 0.0, 0.0, 0.0
        if t < 50.0:
            return 0.2 * (t - 30.0), 0.2, 0.0
        if t < 70.0:
            a = w * (t - 50.0)
            return 4.0 + math.sin(a), w * math.cos(a), -w * w * math.sin(a)
        if t < 90.0:
            return 4.0 - 0.2 * (t - 70.0), -0.2, 0.0
        if t < 110.0:
            a = w * (t - 90.0)
            return -math.sin(a), -w * math.cos(a), w * w * math.sin(a)
        if t < 130.0:
            return 0.2 * (t - 110.0), 0.2, 0.0
        return 4.0, 0.0, 0.0

    def _y(self, t: float) -> tuple[float, float, float]:
        w = self.W
        if t < 10.0:
            return 0.1 * t, 0.1, 0.0
        if t < 50.0:
            return 1.0, 0.0, 0.0
        if t < 70.0:
            a = w * (t - 50.0)
            return 2.0 - math.cos(a), w * math.sin(a), w * w * math.cos(a)
        if t < 90.0:
            return 3.0, 0.0, 0.0
        if t < 110.0:
            a = w * (t - 90.0)
            return 4.0 - math.cos(a), w * math.sin(a), w * w * math.cos(a)
        return 5.0, 0.0, 0.0

    def _psi(self, t: float) -> tuple[float, float, float]:
        w = self.W
        if t < 50.0:
            return 0.0, 0.0, 0.0
        if t < 70.0:
            return w * (t - 50.0), w, 0.0
        if t < 90.0:
            return _PI, 0.0, 0.0
        if t < 110.0:
            return _PI - w * (t - 90.0), -w, 0.0
        return 0.0, 0.0, 0.0

    def _terrain_depth(self, x: float, y: float) -> float:
        return self.z_offset + 5.0 * math.sin(self.K * x) + 4.0 * math.cos(self.K * y)

    def _z(self, t: float, x, y) -> tuple[float, float, float]:
        if t < 30.0:
            return 0.2 * t, 0.2, 0.0
        if t < 130.0:
            k = self.K
            (xd, dx, ddx), (yd, dy, ddy) = x, y
            sx, cx, sy, cy = math.sin(k * xd), math.cos(k * xd), math.sin(k * yd), math.cos(k * yd)
            z = self.z_offset + 5.0 * sx + 4.0 * cy
            dz = 5.0 * k * cx * dx - 4.0 * k * sy * dy
            ddz = 5.0 * k * (cx * ddx - k * sx * dx * dx) - 4.0 * k * (sy * ddy + k * cy * dy * dy)
            return z, dz, ddz
        if t < self.surface_time_s:
            return self.z_end - self.CLIMB_MPS * (t - 130.0), -self.CLIMB_MPS, 0.0
        return 0.0, 0.0, 0.0

    def __call__(self, t: float) -> Reference:
        x = self._x(t)
        y = self._y(t)
        z = self._z(t, x, y)
        p = self._psi(t)
        return Reference((x[0], y[0], z[0], p[0]), (x[1], y[1], z[1], p[1]),
                         (x[2], y[2], z[2], p[2]))


class Hold:
    """Hold a fixed pose (station keeping)."""

    def __init__(self, eta_d: Sequence[float]):
        self.ref = Reference((eta_d[0], eta_d[1], eta_d[2], eta_d[3]), (0.0, 0.0, 0.0, 0.0),
                             (0.0, 0.0, 0.0, 0.0))

    def __call__(self, t: float) -> Reference:
        return self.ref


def make_reference(kind: str, hold_eta=None):
    """A reference by scenario name: ``helix``, ``comb`` or ``hold`` (at ``hold_eta``)."""
    if kind == "helix":
        return Helix()
    if kind == "comb":
        return Comb()
    if kind == "hold":
        if hold_eta is None:
            raise ValueError("a 'hold' reference needs the pose to hold")
        return Hold(hold_eta)
    raise ValueError(f"unknown reference '{kind}' (choose from helix, comb, hold)")
