"""The true vehicle: 4-DOF Lingrui dynamics on the water-relative velocity (DESIGN 8.4).

    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r + g = tau + tau_d        (Eq. 11-12)
    eta'   = J(psi) nu_r + v_c                                     (Eq. 12-13)

integrated by fixed-step classical RK4, the inputs (tau, tau_d, v_c) held over the step. The
plant may carry its own (mismatched) parameters and optional per-axis saturation of tau.
"""
from __future__ import annotations

import math

from autopilot.model import Vec4, VehicleParams
from autopilot.scalars import NTerms


State8 = tuple[float, float, float, float, float, float, float, float]


class RK4:
    """One classical RK4 step of x' = f(x, F, v_c) (Eq. 11-12 in scalars, F = tau + tau_d held
    over the step): ``step(x, F, v_c, h) -> (x_next, mean nu_r')``. The four stages are written
    out, and n(nu_r) = C nu_r + D nu_r + g inside them term for term as in ``n_function``: this
    runs at 1 kHz and the calls would cost more than the arithmetic. A class, not a closure: a
    compiled method call passes its floats natively."""

    def __init__(self, p: VehicleParams):
        self.terms = NTerms(p)                    # n(nu)'s coefficients, as plain floats
        self.i11, self.i22 = 1.0 / p.m11, 1.0 / p.m22
        self.i33, self.i44 = 1.0 / p.m33, 1.0 / p.m44

    def step(self, x: State8, F: Vec4, v_c: tuple[float, float, float], h: float
             ) -> tuple[State8, Vec4]:
        n = self.terms
        m11, m22, dm = n.m11, n.m22, n.dm
        Xu, Yv, Zw, Nr = n.Xu, n.Yv, n.Zw, n.Nr
        Xuu, Yvv, Zww, Nrr = n.Xuu, n.Yvv, n.Zww, n.Nrr
        gz = n.gz
        i11, i22, i33, i44 = self.i11, self.i22, self.i33, self.i44
        F0, F1, F2, F3 = F
        cx, cy, cz = v_c
        h2 = 0.5 * h
        x0, x1, x2, x3, x4, x5, x6, x7 = x
        # k1 = f(x); x, y, z do not enter the dynamics
        u, v, w, r = x4, x5, x6, x7
        c, s = math.cos(x3), math.sin(x3)
        a0, a1, a2, a3 = c * u - s * v + cx, s * u + c * v + cy, w + cz, r
        a4 = (F0 - (-m22 * v * r - (Xu + Xuu * abs(u)) * u)) * i11
        a5 = (F1 - (m11 * u * r - (Yv + Yvv * abs(v)) * v)) * i22
        a6 = (F2 - (-(Zw + Zww * abs(w)) * w + gz)) * i33
        a7 = (F3 - (dm * u * v - (Nr + Nrr * abs(r)) * r)) * i44
        # k2 = f(x + h/2 k1)
        u, v, w, r = x4 + h2 * a4, x5 + h2 * a5, x6 + h2 * a6, x7 + h2 * a7
        c, s = math.cos(x3 + h2 * a3), math.sin(x3 + h2 * a3)
        b0, b1, b2, b3 = c * u - s * v + cx, s * u + c * v + cy, w + cz, r
        b4 = (F0 - (-m22 * v * r - (Xu + Xuu * abs(u)) * u)) * i11
        b5 = (F1 - (m11 * u * r - (Yv + Yvv * abs(v)) * v)) * i22
        b6 = (F2 - (-(Zw + Zww * abs(w)) * w + gz)) * i33
        b7 = (F3 - (dm * u * v - (Nr + Nrr * abs(r)) * r)) * i44
        # k3 = f(x + h/2 k2)
        u, v, w, r = x4 + h2 * b4, x5 + h2 * b5, x6 + h2 * b6, x7 + h2 * b7
        c, s = math.cos(x3 + h2 * b3), math.sin(x3 + h2 * b3)
        c0, c1, c2, c3 = c * u - s * v + cx, s * u + c * v + cy, w + cz, r
        c4 = (F0 - (-m22 * v * r - (Xu + Xuu * abs(u)) * u)) * i11
        c5 = (F1 - (m11 * u * r - (Yv + Yvv * abs(v)) * v)) * i22
        c6 = (F2 - (-(Zw + Zww * abs(w)) * w + gz)) * i33
        c7 = (F3 - (dm * u * v - (Nr + Nrr * abs(r)) * r)) * i44
        # k4 = f(x + h k3)
        u, v, w, r = x4 + h * c4, x5 + h * c5, x6 + h * c6, x7 + h * c7
        c, s = math.cos(x3 + h * c3), math.sin(x3 + h * c3)
        d0, d1, d2, d3 = c * u - s * v + cx, s * u + c * v + cy, w + cz, r
        d4 = (F0 - (-m22 * v * r - (Xu + Xuu * abs(u)) * u)) * i11
        d5 = (F1 - (m11 * u * r - (Yv + Yvv * abs(v)) * v)) * i22
        d6 = (F2 - (-(Zw + Zww * abs(w)) * w + gz)) * i33
        d7 = (F3 - (dm * u * v - (Nr + Nrr * abs(r)) * r)) * i44
        h6 = h / 6.0
        s4, s5 = a4 + 2.0 * (b4 + c4) + d4, a5 + 2.0 * (b5 + c5) + d5
        s6, s7 = a6 + 2.0 * (b6 + c6) + d6, a7 + 2.0 * (b7 + c7) + d7
        return ((x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                 x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2), x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
                 x4 + h6 * s4, x5 + h6 * s5, x6 + h6 * s6, x7 + h6 * s7),
                (s4 / 6.0, s5 / 6.0, s6 / 6.0, s7 / 6.0))


class Plant:
    def __init__(self, params: VehicleParams, dt_s: float = 0.001,
                 eta0: Vec4 = (0.0, 0.0, 0.0, 0.0), nu_r0: Vec4 = (0.0, 0.0, 0.0, 0.0),
                 tau_limit: Vec4 | None = None, surface: bool = False):
        if not dt_s > 0.0:
            raise ValueError(f"plant dt must be > 0, got {dt_s}")
        self.p = params
        self.dt = dt_s
        self.tau_limit = tau_limit
        self.x: State8 = (*eta0, *nu_r0)  # type: ignore[assignment]
        self.t = 0.0
        self.tau_applied: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self.saturated = False
        self._rk4 = RK4(params)
        # The water surface: buoyancy falls with the part of the hull out of the water, so a
        # positively buoyant vehicle floats with a small freeboard instead of rising forever.
        self.hull_height_m = params.dimensions_m[2] if surface else None
        self.nu_r_dot: Vec4 = (0.0, 0.0, 0.0, 0.0)

    @property
    def eta(self) -> Vec4:
        return self.x[0:4]  # type: ignore[return-value]

    @property
    def nu_r(self) -> Vec4:
        return self.x[4:8]  # type: ignore[return-value]

    def nu(self, v_c_ned: tuple[float, float, float]) -> Vec4:
        """Body velocity over ground nu = nu_r + J^T v_c (Eq. 13)."""
        x = self.x
        c, s = math.cos(x[3]), math.sin(x[3])
        return (x[4] + c * v_c_ned[0] + s * v_c_ned[1], x[5] - s * v_c_ned[0] + c * v_c_ned[1],
                x[6] + v_c_ned[2], x[7])

    def _saturate(self, tau: Vec4, lim: Vec4) -> Vec4:
        out = tuple(min(l, max(-l, f)) for f, l in zip(tau, lim))
        self.saturated = out != tuple(tau)
        return out  # type: ignore[return-value]

    def _lost_buoyancy_n(self, h: float) -> float:
        """Buoyancy missing while the hull (``h`` m high) breaks the surface (z is its centre's
        depth; the submerged share grows linearly over the hull height), held over the step."""
        if self.x[2] >= 0.5 * h:
            return 0.0
        submerged = min(1.0, max(0.0, (self.x[2] + 0.5 * h) / h))
        return self.p.buoyancy_n * (1.0 - submerged)

    def step(self, tau: Vec4, tau_d: Vec4, v_c_ned: tuple[float, float, float]) -> State8:
        """Advance one dt under thrust tau, unknown dynamics tau_d and current v_c (NED)."""
        if self.tau_limit is not None:
            tau = self._saturate(tau, self.tau_limit)
        self.tau_applied = tau
        h = self.hull_height_m
        lost = 0.0 if h is None else self._lost_buoyancy_n(h)
        F = (tau[0] + tau_d[0], tau[1] + tau_d[1], tau[2] + tau_d[2] + lost, tau[3] + tau_d[3])
        # nu_r_dot: the mean acceleration through the water over the step (the accelerometer's)
        self.x, self.nu_r_dot = self._rk4.step(self.x, F, v_c_ned, self.dt)
        self.t += self.dt
        return self.x
