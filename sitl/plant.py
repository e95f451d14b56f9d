"""The true vehicle: 4-DOF Lingrui dynamics on the water-relative velocity (DESIGN 8.4).

    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r + g = tau + tau_d        (Eq. 11-12)
    eta'   = J(psi) nu_r + v_c                                     (Eq. 12-13)

integrated by fixed-step classical RK4, the inputs (tau, tau_d, v_c) held over the step. The
plant may carry its own (mismatched) parameters and optional per-axis saturation of tau.
"""
from __future__ import annotations

import math

from autopilot.model import Vec4, VehicleParams

_cos = math.cos
_sin = math.sin

State8 = tuple[float, float, float, float, float, float, float, float]


def _derivative(p: VehicleParams):
    """x' = f(x, F, v_c) of Eq. 11-12 in scalars, F = tau + tau_d (runs four times per step):
    n(nu_r) = C nu_r + D nu_r + g written out as in ``n_function``, term for term, to save a
    call."""
    m11, m22, dm = p.m11, p.m22, p.m22 - p.m11
    Xu, Yv, Zw, Nr = p.X_u, p.Y_v, p.Z_w, p.N_r
    Xuu, Yvv, Zww, Nrr = p.X_uu, p.Y_vv, p.Z_ww, p.N_rr
    gz = p.g_z
    i11, i22, i33, i44 = 1.0 / p.m11, 1.0 / p.m22, 1.0 / p.m33, 1.0 / p.m44

    def f(psi, u, v, w, r, F0, F1, F2, F3, cx, cy, cz):   # x, y, z do not enter the dynamics
        c, s = _cos(psi), _sin(psi)
        return (c * u - s * v + cx, s * u + c * v + cy, w + cz, r,
                (F0 - (-m22 * v * r - (Xu + Xuu * abs(u)) * u)) * i11,
                (F1 - (m11 * u * r - (Yv + Yvv * abs(v)) * v)) * i22,
                (F2 - (-(Zw + Zww * abs(w)) * w + gz)) * i33,
                (F3 - (dm * u * v - (Nr + Nrr * abs(r)) * r)) * i44)

    return f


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
        self._f = _derivative(params)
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
        c, s = _cos(x[3]), _sin(x[3])
        return (x[4] + c * v_c_ned[0] + s * v_c_ned[1], x[5] - s * v_c_ned[0] + c * v_c_ned[1],
                x[6] + v_c_ned[2], x[7])

    def _saturate(self, tau: Vec4) -> Vec4:
        lim = self.tau_limit
        if lim is None:
            self.saturated = False
            return tau
        out = tuple(min(l, max(-l, f)) for f, l in zip(tau, lim))
        self.saturated = out != tuple(tau)
        return out  # type: ignore[return-value]

    def _lost_buoyancy_n(self) -> float:
        """Buoyancy missing while the hull breaks the surface (z is its centre's depth; the
        submerged share grows linearly over the hull height), held over the step."""
        h = self.hull_height_m
        if h is None or self.x[2] >= 0.5 * h:
            return 0.0
        submerged = min(1.0, max(0.0, (self.x[2] + 0.5 * h) / h))
        return self.p.buoyancy_n * (1.0 - submerged)

    def step(self, tau: Vec4, tau_d: Vec4, v_c_ned: tuple[float, float, float]) -> State8:
        """Advance one dt under thrust tau, unknown dynamics tau_d and current v_c (NED)."""
        tau = self._saturate(tau)
        self.tau_applied = tau
        F0, F1, F2, F3 = (tau[0] + tau_d[0], tau[1] + tau_d[1],
                          tau[2] + tau_d[2] + self._lost_buoyancy_n(), tau[3] + tau_d[3])
        cx, cy, cz = v_c_ned
        h = self.dt
        h2 = 0.5 * h
        f = self._f
        x0, x1, x2, x3, x4, x5, x6, x7 = self.x
        a0, a1, a2, a3, a4, a5, a6, a7 = f(x3, x4, x5, x6, x7, F0, F1, F2, F3, cx, cy, cz)
        b0, b1, b2, b3, b4, b5, b6, b7 = f(x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5,
                                           x6 + h2 * a6, x7 + h2 * a7, F0, F1, F2, F3, cx, cy, cz)
        c0, c1, c2, c3, c4, c5, c6, c7 = f(x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5,
                                           x6 + h2 * b6, x7 + h2 * b7, F0, F1, F2, F3, cx, cy, cz)
        d0, d1, d2, d3, d4, d5, d6, d7 = f(x3 + h * c3, x4 + h * c4, x5 + h * c5,
                                           x6 + h * c6, x7 + h * c7, F0, F1, F2, F3, cx, cy, cz)
        h6 = h / 6.0
        s4, s5 = a4 + 2.0 * (b4 + c4) + d4, a5 + 2.0 * (b5 + c5) + d5
        s6, s7 = a6 + 2.0 * (b6 + c6) + d6, a7 + 2.0 * (b7 + c7) + d7
        # Mean acceleration through the water over the step (for the accelerometer).
        self.nu_r_dot = (s4 / 6.0, s5 / 6.0, s6 / 6.0, s7 / 6.0)
        self.x = (x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                  x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2), x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
                  x4 + h6 * s4, x5 + h6 * s5, x6 + h6 * s6, x7 + h6 * s7)
        self.t += h
        return self.x
