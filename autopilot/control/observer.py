"""Ocean-current observer, paper Eq. 32-38, in 4-D with eta and nu_r (erratum 8.8).

    v_c_hat = omega + alpha eta
    omega'  = alpha (-alpha eta - J(psi) nu_r) - alpha omega          (Eq. 38)

so that the estimation error obeys e' = -alpha e for a constant current (Eq. 37) without
differentiating the position. The default start omega(0) = -alpha eta(0) gives a zero
initial estimate; ``zero_omega_start`` is the paper's omega(0) = 0 variant (a fake initial
current alpha eta(0)).
"""
from __future__ import annotations

import math

from autopilot.messages import Vec4, ZERO4
from autopilot.scalars import ssa


class CurrentObserver:
    """Kinematic current observer; integrates omega with explicit Euler at the caller's step."""

    def __init__(self, alpha: float, zero_omega_start: bool = False):
        if not alpha > 0.0:
            raise ValueError(f"observer alpha must be > 0, got {alpha}")
        self.alpha = alpha
        self.zero_omega_start = zero_omega_start
        self.reset()

    def reset(self) -> None:
        self.omega: tuple[float, float, float, float] | None = None
        self.psi_unwrapped = 0.0
        self.psi_last = 0.0
        self.estimate: Vec4 = ZERO4

    def update(self, dt: float, eta: Vec4, j_nu_r: Vec4, eta_dot: Vec4) -> tuple[Vec4, Vec4]:
        """(v_c_hat, v_c_hat') for this sample (NED, 4-D); then omega advances by dt.

        ``j_nu_r`` is J(psi) nu_r. ``eta_dot`` is a measured ground rate, used only for the
        rate d/dt v_c_hat = alpha (eta' - J nu_r - v_c_hat) (Eq. 33) that the controller's
        v_re' needs; the estimate itself never differentiates the position (Eq. 38)."""
        a = self.alpha
        psi = eta[3]
        if self.omega is None:
            self.psi_unwrapped = self.psi_last = psi
            self.omega = ZERO4 if self.zero_omega_start else (-a * eta[0], -a * eta[1],
                                                               -a * eta[2], -a * psi)
        # Continuous heading: a wrapped psi jumping by 2 pi must not look like a current.
        self.psi_unwrapped += ssa(psi - self.psi_last)
        self.psi_last = psi
        x, y, z, psi = eta[0], eta[1], eta[2], self.psi_unwrapped
        o0, o1, o2, o3 = self.omega
        vc = (o0 + a * x, o1 + a * y, o2 + a * z, o3 + a * psi)
        self.estimate = vc
        if dt > 0.0:
            k = dt * a
            self.omega = (o0 + k * (-a * x - j_nu_r[0] - o0), o1 + k * (-a * y - j_nu_r[1] - o1),
                          o2 + k * (-a * z - j_nu_r[2] - o2), o3 + k * (-a * psi - j_nu_r[3] - o3))
        rate = (a * (eta_dot[0] - j_nu_r[0] - vc[0]), a * (eta_dot[1] - j_nu_r[1] - vc[1]),
                a * (eta_dot[2] - j_nu_r[2] - vc[2]), a * (eta_dot[3] - j_nu_r[3] - vc[3]))
        return vc, rate

    @property
    def speed_direction(self) -> tuple[float, float]:
        """Horizontal current estimate as (speed m/s, direction rad from north, towards)."""
        vx, vy = self.estimate[0], self.estimate[1]
        return math.hypot(vx, vy), math.atan2(vy, vx)
