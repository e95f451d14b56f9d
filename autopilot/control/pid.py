"""Cascaded PID baseline of the kind ArduSub users run (not in the paper).

Position P in NED -> body velocity command (reference velocity fed forward) -> velocity PID on
the velocity over ground, reference acceleration fed forward; the output acceleration is scaled
by the rigid-body plus added mass and the buoyancy trim g is added, so the gains are per unit
mass. The integrator's contribution is bounded by vel_IMAX (anti-windup).
"""
from __future__ import annotations

import math

from autopilot.control.base import StepClock, short_axes
from autopilot.control.gains import PIDGains
from autopilot.messages import Reference, Vec4, VehicleState
from autopilot.model import VehicleParams, ssa


class CascadedPID:
    def __init__(self, vehicle: VehicleParams, gains: PIDGains):
        self.name = "PID"
        self.p = vehicle
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        self.clock = StepClock()
        self.integral = [0.0] * 4       # m/s^2 (already times vel_I)
        self.v_err_last: list[float] | None = None
        self.tau = (0.0, 0.0, 0.0, 0.0)
        self.hold = (False, False, False, False)

    def limited(self, tau_achieved: Vec4) -> None:
        self.hold = short_axes(self.tau, tau_achieved)

    def step(self, t: float, ref: Reference, state: VehicleState) -> Vec4:
        dt = self.clock.dt(t)
        g = self.gains
        eta, nu = state.eta, state.nu
        ed, ded, dded = ref.eta_d, ref.deta_d, ref.ddeta_d
        c, s = math.cos(eta[3]), math.sin(eta[3])
        e = (ed[0] - eta[0], ed[1] - eta[1], ed[2] - eta[2], ssa(ed[3] - eta[3]))
        v_ned = [ded[i] + g.pos_P[i] * e[i] for i in range(4)]
        v_cmd = (c * v_ned[0] + s * v_ned[1], -s * v_ned[0] + c * v_ned[1], v_ned[2], v_ned[3])
        a_ff = (c * dded[0] + s * dded[1], -s * dded[0] + c * dded[1], dded[2], dded[3])
        v_err = [v_cmd[i] - nu[i] for i in range(4)]
        last = self.v_err_last if self.v_err_last is not None else v_err
        self.v_err_last = v_err
        a = [0.0] * 4
        for i in range(4):
            bound = g.vel_IMAX[i]
            if not self.hold[i]:
                self.integral[i] = min(bound, max(-bound,
                                                  self.integral[i] + g.vel_I[i] * v_err[i] * dt))
            d_term = g.vel_D[i] * (v_err[i] - last[i]) / dt if dt > 0.0 else 0.0
            a[i] = a_ff[i] + g.vel_P[i] * v_err[i] + self.integral[i] + d_term
        p = self.p
        self.tau = (p.m11 * a[0], p.m22 * a[1], p.m33 * a[2] + p.g_z, p.m44 * a[3])
        return self.tau
