"""Conventional sliding-mode control, paper Eq. 14-19 (erratum 8.5).

    eta_e = eta_d - eta,  S = K eta_e + eta_e'                                   (Eq. 14-15)
    tau   = C(nu_r) nu_r + D(nu_r) nu_r + g
            + M J^-1 [rho arctan(S/sigma) + K eta_e' + eta_d'' - J' nu_r]       (Eq. 19)

The paper's prefactor J M^-1 is read as M J^-1 (erratum 8.5). eta' inside S is the ground rate
J nu (``eta_dot = ground``) or the water-relative J nu_r (``water``: blind to the current).
"""
from __future__ import annotations

import math

from autopilot.control.base import StepClock
from autopilot.control.gains import SMCGains
from autopilot.messages import Reference, Vec4, VehicleState
from autopilot.model import VehicleParams, n_function, ssa

_atan = math.atan
_cos = math.cos
_sin = math.sin


class SMC:
    def __init__(self, vehicle: VehicleParams, gains: SMCGains):
        self.name = "SMC" if gains.eta_dot == "ground" else "SMC-water"
        self.p = vehicle
        self._n = n_function(vehicle)
        self.gains = gains
        self.clock = StepClock()
        self.surface: Vec4 = (0.0, 0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.clock = StepClock()

    def limited(self, tau_achieved: Vec4) -> None:
        """SMC has no integrator to hold."""

    def step(self, t: float, ref: Reference, state: VehicleState) -> Vec4:
        self.clock.dt(t)  # SMC has no integrator; kept so every controller sees the same clock
        g = self.gains
        K, rho, inv_sigma = g.K, g.rho, 1.0 / g.sigma
        eta, nu_r = state.eta, state.nu_r
        rate = state.nu if g.eta_dot == "ground" else nu_r
        ed, ded, dded = ref.eta_d, ref.deta_d, ref.ddeta_d
        c, s = _cos(eta[3]), _sin(eta[3])
        u_r, v_r, r = nu_r[0], nu_r[1], nu_r[3]

        e = (ed[0] - eta[0], ed[1] - eta[1], ed[2] - eta[2], ssa(ed[3] - eta[3]))
        e_dot = (ded[0] - (c * rate[0] - s * rate[1]), ded[1] - (s * rate[0] + c * rate[1]),
                 ded[2] - rate[2], ded[3] - rate[3])
        S = tuple(K[i] * e[i] + e_dot[i] for i in range(4))
        self.surface = S
        a = [dded[i] + K[i] * e_dot[i] + rho[i] * _atan(S[i] * inv_sigma) for i in range(4)]
        a[0] -= r * (-s * u_r - c * v_r)  # - J'(psi) nu_r
        a[1] -= r * (c * u_r - s * v_r)
        p = self.p
        n = self._n(u_r, v_r, nu_r[2], r)
        return (p.m11 * (c * a[0] + s * a[1]) + n[0],
                p.m22 * (-s * a[0] + c * a[1]) + n[1],
                p.m33 * a[2] + n[2],
                p.m44 * a[3] + n[3])
