"""Double-loop SMC (DSMC, paper Eq. 20-31) and OSMC = DSMC + ocean-current observer (Eq. 38).

Outer (position) loop, Eq. 20 and 25 with erratum 8.6:
    S_eta = eta_e + K_eta int(eta_e)
    v_re  = J^-1 (eta_d' + K_eta eta_e + rho tanh(S_eta/sigma) - v_c_hat)     (v_c_hat = 0: DSMC)
Inner (velocity) loop on the water-relative velocity, Eq. 26-31 with erratum 8.7:
    v_e = v_re - nu_r,  s_v = v_e + K_v int(v_e)
    tau = M (v_re' + K_v v_e) + C(nu_r) nu_r + D(nu_r) nu_r + g + chi + Gamma tanh(s_v/theta)
    chi' = Psi s_v                    (Eq. 30: chi converges to -tau_d)

v_re' is taken analytically (erratum 8.7: dropping it makes errors 3-6x worse), with the
measured ground rate eta' = J nu for eta_e' and the observer's own rate for v_c_hat'.
Integrators are explicit Euler on the sample interval.
"""
from __future__ import annotations

import math
from typing import Final

from autopilot.control.base import StepClock, short_axes
from autopilot.control.gains import DSMCGains
from autopilot.control.observer import CurrentObserver
from autopilot.messages import ZERO4, Reference, Vec4, VehicleState
from autopilot.model import VehicleParams
from autopilot.scalars import NTerms, ssa

_tanh: Final = math.tanh


class DSMC:
    """DSMC, or OSMC when given a CurrentObserver."""

    def __init__(self, vehicle: VehicleParams, gains: DSMCGains,
                 observer: CurrentObserver | None = None):
        self.name = "OSMC" if observer is not None else "DSMC"
        self.p = vehicle
        self._n = NTerms(vehicle)
        self.gains = gains
        self.observer = observer
        self.reset()

    def reset(self) -> None:
        self.clock = StepClock()
        self.int_eta_e = [0.0] * 4   # int(eta_e) dt, Eq. 20
        self.int_v_e = [0.0] * 4     # int(v_e) dt, Eq. 26
        self.chi = [0.0] * 4         # int(Psi s_v) dt, Eq. 30
        self.v_re: Vec4 = ZERO4
        self.s_v: Vec4 = ZERO4
        self.tau: Vec4 = ZERO4
        self.hold = (False, False, False, False)   # body axes whose integrators are held
        self.current_estimate: Vec4 = ZERO4
        if self.observer is not None:
            self.observer.reset()

    def limited(self, tau_achieved: Vec4) -> None:
        self.hold = short_axes(self.tau, tau_achieved)

    @property
    def tau_d_estimate(self) -> Vec4:
        """The adaptive term's estimate of the unknown dynamics tau_d (N, N m)."""
        return tuple(-x for x in self.chi)  # type: ignore[return-value]

    def step(self, t: float, ref: Reference, state: VehicleState) -> Vec4:
        # Written out axis by axis: this runs at up to 1 kHz in pure Python (issue 2 speed
        # target), and M, D, Gamma, ... are diagonal, so each axis is a few scalar operations.
        dt = self.clock.dt(t)
        g = self.gains
        K0, K1, K2, K3 = g.K_eta
        rho0, rho1, rho2, rho3 = g.rho
        inv_sigma, inv_theta = 1.0 / g.sigma, 1.0 / g.theta
        eta, nu, nu_r = state.eta, state.nu, state.nu_r
        ed, ded, dded = ref.eta_d, ref.deta_d, ref.ddeta_d
        c, s = math.cos(eta[3]), math.sin(eta[3])
        u, v, w_, r = nu
        ur, vr, wr, rr = nu_r

        # Measured ground rate eta' = J nu (Eq. 4), for eta_e' in v_re'.
        dx, dy, dz, dpsi = c * u - s * v, s * u + c * v, w_, r
        if self.observer is not None:
            jx, jy = c * ur - s * vr, s * ur + c * vr     # J nu_r
            (vc0, vc1, vc2, vc3), (vcd0, vcd1, vcd2, vcd3) = self.observer.update(
                dt, eta, (jx, jy, wr, rr), (dx, dy, dz, dpsi))
            self.current_estimate = (vc0, vc1, vc2, vc3)
        else:
            vc0 = vc1 = vc2 = vc3 = vcd0 = vcd1 = vcd2 = vcd3 = 0.0

        # Outer loop, Eq. 20-25: w = J v_re = eta_d' + K eta_e + rho tanh(S_eta/sigma) - v_c_hat.
        # Integrators hold on axes the thrusters could not serve last step (anti-windup; the
        # paper assumes unlimited thrust): surge or sway short holds both x and y.
        e0, e1, e2, e3 = ed[0] - eta[0], ed[1] - eta[1], ed[2] - eta[2], ssa(ed[3] - eta[3])
        ie = self.int_eta_e
        h0, h1, h2, h3 = self.hold
        if not (h0 or h1):
            ie[0] += e0 * dt
            ie[1] += e1 * dt
        if not h2:
            ie[2] += e2 * dt
        if not h3:
            ie[3] += e3 * dt
        th0 = _tanh((e0 + K0 * ie[0]) * inv_sigma)
        th1 = _tanh((e1 + K1 * ie[1]) * inv_sigma)
        th2 = _tanh((e2 + K2 * ie[2]) * inv_sigma)
        th3 = _tanh((e3 + K3 * ie[3]) * inv_sigma)
        w0 = ded[0] + K0 * e0 + rho0 * th0 - vc0
        w1 = ded[1] + K1 * e1 + rho1 * th1 - vc1
        w2 = ded[2] + K2 * e2 + rho2 * th2 - vc2
        w3 = ded[3] + K3 * e3 + rho3 * th3 - vc3
        # w' with eta_e' = eta_d' - eta' and S_eta' = eta_e' + K eta_e (Eq. 21).
        de0, de1, de2, de3 = ded[0] - dx, ded[1] - dy, ded[2] - dz, ded[3] - dpsi
        wd0 = dded[0] + K0 * de0 + rho0 * (1.0 - th0 * th0) * inv_sigma * (de0 + K0 * e0) - vcd0
        wd1 = dded[1] + K1 * de1 + rho1 * (1.0 - th1 * th1) * inv_sigma * (de1 + K1 * e1) - vcd1
        wd2 = dded[2] + K2 * de2 + rho2 * (1.0 - th2 * th2) * inv_sigma * (de2 + K2 * e2) - vcd2
        wd3 = dded[3] + K3 * de3 + rho3 * (1.0 - th3 * th3) * inv_sigma * (de3 + K3 * e3) - vcd3
        # v_re = J^T w (Eq. 25) and v_re' = (J^T)' w + J^T w'.
        vre0, vre1 = c * w0 + s * w1, -s * w0 + c * w1
        self.v_re = (vre0, vre1, w2, w3)
        dvre0 = r * vre1 + c * wd0 + s * wd1
        dvre1 = -r * vre0 - s * wd0 + c * wd1

        # Inner loop, Eq. 26-31, on nu_r.
        p = self.p
        n0, n1, n2, n3 = self._n.n(ur, vr, wr, rr)
        Kv0, Kv1, Kv2, Kv3 = g.K_v
        P0, P1, P2, P3 = g.Psi
        G0, G1, G2, G3 = g.Gamma
        ve0, ve1, ve2, ve3 = vre0 - ur, vre1 - vr, w2 - wr, w3 - rr
        iv, chi = self.int_v_e, self.chi
        dt0, dt1, dt2, dt3 = (0.0 if h0 else dt), (0.0 if h1 else dt), (0.0 if h2 else dt), \
            (0.0 if h3 else dt)
        iv[0] += ve0 * dt0
        iv[1] += ve1 * dt1
        iv[2] += ve2 * dt2
        iv[3] += ve3 * dt3
        sv0, sv1, sv2, sv3 = ve0 + Kv0 * iv[0], ve1 + Kv1 * iv[1], ve2 + Kv2 * iv[2], ve3 + Kv3 * iv[3]
        chi[0] += P0 * sv0 * dt0
        chi[1] += P1 * sv1 * dt1
        chi[2] += P2 * sv2 * dt2
        chi[3] += P3 * sv3 * dt3
        self.s_v = (sv0, sv1, sv2, sv3)
        self.tau = (p.m11 * (dvre0 + Kv0 * ve0) + n0 + chi[0] + G0 * _tanh(sv0 * inv_theta),
                    p.m22 * (dvre1 + Kv1 * ve1) + n1 + chi[1] + G1 * _tanh(sv1 * inv_theta),
                    p.m33 * (wd2 + Kv2 * ve2) + n2 + chi[2] + G2 * _tanh(sv2 * inv_theta),
                    p.m44 * (wd3 + Kv3 * ve3) + n3 + chi[3] + G3 * _tanh(sv3 * inv_theta))
        return self.tau
