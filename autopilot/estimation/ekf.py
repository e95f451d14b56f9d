"""Extended Kalman filter for the 4-DOF vehicle (DESIGN 4.2): IMU-driven prediction, depth,
magnetometer heading, position fixes and the DVL's bottom and water tracks.

State (14): ``autopilot/estimation/state.py`` (eta, nu over ground, the horizontal current,
the gyro-z and accelerometer biases); nu_r = nu - J(psi)^T v_c (the velocity through the
water) is derived, not a state. r is the bias-corrected gyro of the last IMU sample (its row of
the Jacobian holds only -1 on b_gz), so its covariance is the gyro noise plus the bias
uncertainty.

Intervals longer than ``max_step_s`` are split into sub-steps (at most ``max_substeps``).
``position_valid`` is latched False when the position sigma passes its limit during
prediction, and cleared by the next accepted fix.

Prediction (roll = pitch = 0), with the IMU as the motion input, over dt = imu.time_s - t::

    r'    = gyro_z - b_gz                                   (r is the bias-corrected gyro)
    psi  += dt r'
    x, y += dt J(psi_mid) [u, v]                            (psi_mid = psi + dt r' / 2)
    z    += dt w
    u    += dt (f_x - b_ax + r' v)                          (nu' = a_body - omega x nu)
    v    += dt (f_y - b_ay - r' u)
    w    += dt (f_z - b_az + g)                             (gravity: f = (0, 0, -g) at rest)
    v_c  *= exp(-dt / T_c)  (or held: random walk when T_c = 0)
    biases held (random walks)

with process noise from the densities in ``config/estimator/*.yaml`` (gyro and accelerometer
white noise enter psi/r and u/v/w; the current and the biases are driven random walks).

Measurements are sequential scalar updates (each row of H has 1 to 4 non-zeros):

- magnetometer (inside ``predict`` when ``imu.mag_gauss`` is set): psi = atan2(-m_y, m_x) +
  declination, with a wrap-aware innovation and sigma = mag noise / |horizontal field|;
- depth: z;
- position fix: x, y with sigma_m from the fix, behind a 2-dof chi-square gate (``outliers``
  counts the gated fixes; after ``position_reinit_after`` consecutive ones the next fix
  re-initialises x, y so that a filter that lost its position can recover);
- DVL bottom track: u, v, w (a sample beyond ``gate.velocity_sigma`` on any axis is not fused,
  nor is a compass heading beyond ``gate.heading_sigma``: ``velocity_ratio``, ``compass_ratio``
  are those test ratios, 1.0 at the gate, for the EKF failsafe);  water track: u_r = u - (c vc_n + s vc_e),
  v_r = v - (-s vc_n + c vc_e), w_r = w. With both tracks (or fixes plus the water track) the
  current is observable.

The first magnetometer heading, depth sample and position fix initialise psi, z and x/y
directly (value and variance; their correlations zeroed) instead of an update from the
uninformed prior.

Time comes only from the samples; the first sample of any kind sets the clock. A sample newer
than the filter time first propagates the filter to its time (holding the last IMU input;
before any IMU sample only the clock moves); a sample *older* than the filter time is
applied at the current filter time, as if it had been taken now: no retrodiction (``stale``
counts them). A sample with a NaN or inf anywhere (or a magnetometer with no horizontal field)
is rejected whole, counted in ``rejected``, and leaves the state untouched.
"""
from __future__ import annotations

import math
from typing import Final

import numpy as np

from autopilot.estimation.config import EstimatorConfig, load_estimator_config
from autopilot.estimation.state import IBAX, IBAY, IBAZ, IBG, IPSI, IR, IU, IV, IVCE, IVCN, \
    IW, IX, IY, IZ, N_STATES, STATE_NAMES, at, flat_view, variance  # noqa: F401 (re-exported)
from autopilot.messages import DepthSample, DvlVelocity, Estimate, ImuSample, PositionFix, \
    VehicleState
from autopilot.scalars import isfinite, ssa

# Headings already in [-pi, pi) are kept as they are (bit for bit: model.ssa's formula could
# round them by an ulp, and on the hot path no call is made); only the others go through ssa.
_PI: Final = math.pi


class Estimator:
    """The EKF. Pure and clock-free: its time is the last sample's (see the module doc)."""

    def __init__(self, config: EstimatorConfig | None = None):
        self.config = config if config is not None else load_estimator_config("default")
        c = self.config
        self._g = c.gravity_mps2
        self._max_step = c.max_step_s
        self._max_substeps = c.max_substeps
        self._depth_var = c.depth_sigma_m ** 2
        self._mag_noise = c.mag_noise_gauss
        self._hdg_min = c.heading_sigma_min_rad
        self._decl = c.mag_declination_rad
        self._pos_min = c.min_position_sigma_m
        self._dvl_min = c.min_dvl_sigma_mps
        self._gate = c.position_chi2
        self._reinit_after = c.position_reinit_after
        self._valid_sigma = c.position_valid_sigma_m
        self._vel_gate = c.velocity_gate_sigma
        self._hdg_gate = c.heading_gate_sigma
        self._P0 = np.diag(np.square([
            c.sigma0_position_m, c.sigma0_position_m, c.sigma0_depth_m, c.sigma0_heading_rad,
            c.sigma0_velocity_mps, c.sigma0_velocity_mps, c.sigma0_velocity_mps,
            c.sigma0_yaw_rate_radps, c.sigma0_current_mps, c.sigma0_current_mps,
            c.sigma0_gyro_bias_radps, c.sigma0_accel_bias_mps2, c.sigma0_accel_bias_mps2,
            c.sigma0_accel_bias_mps2]))
        # The state as a list of floats (its scalars read and written natively when compiled);
        # the covariance and the work buffers in numpy, allocated once.
        self._x = [0.0] * N_STATES
        self._P = self._P0.copy()
        self._F = np.eye(N_STATES)
        self._FT = self._F.T            # a view: follows every in-place change of F
        self._T = np.empty((N_STATES, N_STATES))
        self._Q = np.zeros((N_STATES, N_STATES))
        self._h = np.zeros(N_STATES)
        self._ph = np.empty(N_STATES)   # P h
        self._k = np.empty(N_STATES)    # gain
        self._q_dt = -1.0
        self._phi = 1.0
        # Flat memoryviews of P and F: their scalars read and written as Python floats (the
        # same doubles) for a fraction of numpy's indexing cost.
        self._Pv = flat_view(self._P)
        self._Fv = flat_view(self._F)
        self._rows = [self._P[i] for i in range(N_STATES)]   # views: P is updated in place
        # k ph^T as the matrix product of a column and a row: each element the one product
        # k_i ph_j (the same double as a broadcast multiply), a BLAS call without numpy's
        # broadcasting set-up (half the cost for a 14 x 14 outer product)
        self._k_column = self._k[:, None]
        self._row_matrices = [self._P[i:i + 1] for i in range(N_STATES)]   # P's rows, 1 x N
        self._ph_row = self._ph[None, :]
        self.reset()

    @classmethod
    def from_config(cls, name_or_path: str = "default") -> "Estimator":
        """``config/estimator/<name>.yaml`` (or a YAML path)."""
        return cls(load_estimator_config(name_or_path))

    # ------------------------------------------------------------------ state management

    def reset(self, time_s: float | None = None) -> None:
        """Back to the prior: state zero, covariance from ``initial_sigma``, counters zero."""
        self._x = [0.0] * N_STATES
        self._P[:] = self._P0
        self._t = time_s
        self._input: tuple[float, float, float, float] | None = None   # last (g_z, f_x, f_y, f_z)
        self._heading_init = False
        self._depth_init = False
        self._position_init = False
        self._position_lost = False     # latched when sigma passes the limit, until a fix
        self._consecutive_outliers = 0
        self._steps = 0
        self.rejected = 0          # samples with a NaN/inf (or a zero horizontal field)
        self.outliers = 0          # position fixes rejected by the chi-square gate
        self.stale = 0             # samples older than the filter time, applied at it
        self.gated = 0             # DVL and compass samples beyond their innovation gate
        self.velocity_ratio = 0.0  # innovation test ratios of the last DVL / compass sample
        self.compass_ratio = 0.0

    @property
    def time_s(self) -> float | None:
        return self._t

    @property
    def state_vector(self) -> np.ndarray:
        """A copy of the 14-state vector (order ``STATE_NAMES``)."""
        return np.array(self._x)

    @property
    def covariance(self) -> np.ndarray:
        """A copy of the 14 x 14 covariance."""
        return self._P.copy()

    # ------------------------------------------------------------------ prediction

    def _set_step(self, dt: float) -> None:
        """Discrete process noise and the constant Jacobian entries for a step of dt."""
        c = self.config
        Q = self._Q
        F = self._F
        gd2 = c.gyro_noise_density ** 2
        ad2 = c.accel_noise_density ** 2
        pd2 = c.position_noise_density ** 2
        Q[IX, IX] = Q[IY, IY] = Q[IZ, IZ] = pd2 * dt
        # psi integrates the same gyro sample that r is: correlated noise.
        Q[IPSI, IPSI] = gd2 * dt
        Q[IR, IR] = gd2 / max(dt, 1e-3)
        Q[IPSI, IR] = Q[IR, IPSI] = gd2 * dt / max(dt, 1e-3)
        Q[IU, IU] = Q[IV, IV] = Q[IW, IW] = ad2 * dt
        tc = c.current_time_constant_s
        qc2 = c.current_noise_density ** 2
        if tc > 0.0:
            phi = math.exp(-dt / tc)
            qc = qc2 * tc * 0.5 * (1.0 - phi * phi)
        else:
            phi = 1.0
            qc = qc2 * dt
        self._phi = phi
        Q[IVCN, IVCN] = Q[IVCE, IVCE] = qc
        Q[IBG, IBG] = c.gyro_bias_random_walk ** 2 * dt
        Q[IBAX, IBAX] = Q[IBAY, IBAY] = Q[IBAZ, IBAZ] = c.accel_bias_random_walk ** 2 * dt
        F[IZ, IW] = dt
        F[IPSI, IR] = 0.0
        F[IPSI, IBG] = -dt
        F[IU, IBAX] = -dt
        F[IV, IBAY] = -dt
        F[IW, IBAZ] = -dt
        F[IR, IR] = 0.0
        F[IR, IBG] = -1.0
        F[IVCN, IVCN] = F[IVCE, IVCE] = phi
        self._q_dt = dt

    def _propagate(self, dt: float, gz: float, fx: float, fy: float, fz: float) -> None:
        n = 1
        if dt > self._max_step:
            n = min(math.ceil(dt / self._max_step), self._max_substeps)
            dt = dt / n
        if abs(dt - self._q_dt) > 1e-9:
            self._set_step(dt)
        x = self._x
        F = self._F
        Fv = self._Fv
        P = self._P
        T = self._T
        g = self._g
        phi = self._phi
        for _ in range(n):
            px, py, pz, psi, u, v, w, r, vcn, vce, bg, bax, bay, baz = x
            r1 = gz - bg
            psi1 = psi + dt * r1
            if not -_PI <= psi1 < _PI:
                psi1 = ssa(psi1)
            pm = psi + 0.5 * dt * r1
            c = math.cos(pm)
            s = math.sin(pm)
            ax = fx - bax + r1 * v
            ay = fy - bay - r1 * u
            x = [px + dt * (c * u - s * v), py + dt * (s * u + c * v), pz + dt * w,
                 psi1, u + dt * ax, v + dt * ay, w + dt * (fz - baz + g), r1,
                 phi * vcn, phi * vce, bg, bax, bay, baz]
            # Jacobian of the step with respect to the state before it (in place).
            Fv[at(IX, IPSI)] = -dt * (s * u + c * v)
            Fv[at(IX, IU)] = dt * c
            Fv[at(IX, IV)] = -dt * s
            Fv[at(IY, IPSI)] = dt * (c * u - s * v)
            Fv[at(IY, IU)] = dt * s
            Fv[at(IY, IV)] = dt * c
            Fv[at(IU, IV)] = dt * r1
            Fv[at(IU, IBG)] = -dt * v
            Fv[at(IV, IU)] = -dt * r1
            Fv[at(IV, IBG)] = dt * u
            np.dot(F, P, out=T)
            np.dot(T, self._FT, out=P)
            P += self._Q
        self._x = x
        if self._position_init and not self._position_lost:
            if self._position_sigma() > self._valid_sigma:
                self._position_lost = True
        self._steps += 1
        if self._steps & 63 == 0:          # keep P symmetric against round-off
            np.add(P, P.T, out=T)
            np.multiply(T, 0.5, out=P)

    def _advance(self, t: float) -> None:
        """Bring the filter to sample time t (never backwards: an older t is applied now)."""
        if self._t is None:
            self._t = t
        elif t > self._t:
            u = self._input
            if u is not None:
                self._propagate(t - self._t, u[0], u[1], u[2], u[3])
            self._t = t
        elif t < self._t:
            self.stale += 1

    def predict(self, imu: ImuSample) -> None:
        """Propagate to ``imu.time_s`` with this sample's gyro z and specific force as the motion
        input over the interval that ends at it (as a delta-angle / delta-velocity IMU reports
        it; it is also held for measurements that arrive ahead of the next IMU sample); then
        update the heading from the magnetometer when ``imu.mag_gauss`` is set. The first
        sample only sets the time."""
        t = imu.time_s
        g0, g1, g2 = imu.gyro_radps
        f0, f1, f2 = imu.accel_mps2
        mag = imu.mag_gauss
        total = t + g0 + g1 + g2 + f0 + f1 + f2       # NaN/inf anywhere -> not finite
        if mag is not None:
            mx, my, mz = mag
            total += mx + my + mz
        if not isfinite(total):
            self.rejected += 1
            return
        if mag is not None:
            mh = math.sqrt(mx * mx + my * my)
            if not mh > 1e-9:
                self.rejected += 1
                return
        self._input = (g2, f0, f1, f2)
        self._advance(t)
        if mag is not None:
            psi_m = math.atan2(-my, mx) + self._decl
            if not -_PI <= psi_m < _PI:
                psi_m = ssa(psi_m)
            sig = self._mag_noise / mh
            if sig < self._hdg_min:
                sig = self._hdg_min
            if not self._heading_init:
                self._init_states((IPSI,), (psi_m,), sig * sig)
                self._heading_init = True
            else:
                innov = psi_m - self._x[IPSI]
                if not -_PI <= innov < _PI:
                    innov = ssa(innov)
                p_psi: float = self._Pv[at(IPSI, IPSI)]
                ratio = abs(innov) / (self._hdg_gate * math.sqrt(p_psi + sig * sig))
                self.compass_ratio = ratio
                if ratio > 1.0:
                    self.gated += 1
                else:
                    self._update_index(IPSI, innov, sig * sig)

    # ------------------------------------------------------------------ measurement updates

    def _init_states(self, idx: tuple[int, ...], values: tuple[float, ...], var: float) -> None:
        P = self._P
        x = self._x
        for i, val in zip(idx, values):
            x[i] = val
            P[i, :] = 0.0
            P[:, i] = 0.0
            P[i, i] = var

    def _update_index(self, i: int, innov: float, var: float) -> None:
        """Scalar update of a measurement of state i (H = e_i). P is symmetric: row = column,
        so P h is P's row i, read in place (P changes only once k ph^T is formed)."""
        P = self._P
        ph = self._rows[i]
        k = self._k
        p_ii: float = self._Pv[at(i, i)]
        np.multiply(ph, 1.0 / (p_ii + var), out=k)
        self._correct(k, innov)
        np.dot(self._k_column, self._row_matrices[i], out=self._T)
        P -= self._T

    def _update_row(self, innov: float, var: float) -> None:
        """Scalar update with the measurement row in ``self._h`` (cleared afterwards)."""
        P = self._P
        h = self._h
        ph = self._ph
        k = self._k
        T = self._T
        np.dot(P, h, out=ph)
        np.multiply(ph, 1.0 / (float(np.dot(h, ph)) + var), out=k)
        self._correct(k, innov)
        np.dot(self._k_column, self._ph_row, out=T)
        P -= T
        h[:] = 0.0

    def _correct(self, k: np.ndarray, innov: float) -> None:
        """x += k innov (each element as numpy's k * innov then x + that would round it), the
        heading wrapped."""
        x = self._x
        gain: list[float] = k.tolist()
        for i in range(N_STATES):
            x[i] = x[i] + gain[i] * innov
        psi = x[IPSI]
        if not -_PI <= psi < _PI:
            x[IPSI] = ssa(psi)

    def _admit(self, time_s: float, total: float) -> bool:
        """False (counted in ``rejected``) for a sample with a NaN or inf, ``total`` being the
        sum of its numbers; else the filter is brought to its time."""
        if not isfinite(total):
            self.rejected += 1
            return False
        self._advance(time_s)
        return True

    def update_depth(self, s: DepthSample) -> None:
        d = s.depth_m
        if not self._admit(s.time_s, s.time_s + d):
            return
        if not self._depth_init:
            self._init_states((IZ,), (d,), self._depth_var)
            self._depth_init = True
        else:
            self._update_index(IZ, d - self._x[IZ], self._depth_var)

    def update_position(self, s: PositionFix) -> None:
        n, e, sig = s.north_m, s.east_m, s.sigma_m
        if not self._admit(s.time_s, s.time_s + n + e + sig):
            return
        var = variance(sig, self._pos_min)
        if not self._position_init:
            self._init_states((IX, IY), (n, e), var)
            self._position_init = True
            self._position_lost = False
            return
        P = self._P
        x = self._x
        e0 = n - x[IX]
        e1 = e - x[IY]
        a = P[IX, IX] + var
        b = P[IX, IY]
        d = P[IY, IY] + var
        d2 = (d * e0 * e0 - 2.0 * b * e0 * e1 + a * e1 * e1) / (a * d - b * b)
        if not d2 <= self._gate:
            self.outliers += 1
            self._consecutive_outliers += 1
            if self._reinit_after and self._consecutive_outliers >= self._reinit_after:
                self._init_states((IX, IY), (n, e), var)
                self._consecutive_outliers = 0
                self._position_lost = False
            return
        self._consecutive_outliers = 0
        self._update_index(IX, e0, var)
        self._update_index(IY, e - x[IY], var)
        self._position_lost = False

    def update_dvl(self, s: DvlVelocity) -> None:
        v0, v1, v2 = s.velocity_mps
        sig = s.sigma_mps
        if not self._admit(s.time_s, s.time_s + v0 + v1 + v2 + sig):
            return
        var = variance(sig, self._dvl_min)
        x = self._x
        if not self._velocity_gate(s, var):
            self.gated += 1
            return
        if s.bottom_track:
            self._update_index(IU, v0 - x[IU], var)
            self._update_index(IV, v1 - x[IV], var)
            self._update_index(IW, v2 - x[IW], var)
            return
        h = self._h
        psi, u, vcn, vce = x[IPSI], x[IU], x[IVCN], x[IVCE]
        c = math.cos(psi)
        s_ = math.sin(psi)
        h[IU] = 1.0
        h[IPSI] = s_ * vcn - c * vce
        h[IVCN] = -c
        h[IVCE] = -s_
        self._update_row(v0 - (u - c * vcn - s_ * vce), var)
        psi, v, vcn, vce = x[IPSI], x[IV], x[IVCN], x[IVCE]
        c = math.cos(psi)
        s_ = math.sin(psi)
        h[IV] = 1.0
        h[IPSI] = c * vcn + s_ * vce
        h[IVCN] = s_
        h[IVCE] = -c
        self._update_row(v1 - (v + s_ * vcn - c * vce), var)
        self._update_index(IW, v2 - x[IW], var)

    def _velocity_gate(self, s: DvlVelocity, var: float) -> bool:
        """The sample's test ratio (largest over the axes, each innovation against its
        predicted sigma, before any of them is fused) into ``velocity_ratio``; False beyond
        the gate. The water track is taken against u_r, v_r without the heading's share of
        the innovation variance (small next to the velocity's and the current's)."""
        x = self._x
        P = self._P
        v0, v1, v2 = s.velocity_mps
        if s.bottom_track:
            innov = (v0 - x[IU], v1 - x[IV], v2 - x[IW])
            pvar = (P[IU, IU], P[IV, IV], P[IW, IW])
        else:
            c, s_ = math.cos(x[IPSI]), math.sin(x[IPSI])
            innov = (v0 - (x[IU] - c * x[IVCN] - s_ * x[IVCE]),
                     v1 - (x[IV] + s_ * x[IVCN] - c * x[IVCE]), v2 - x[IW])
            pvar = (P[IU, IU] + c * c * P[IVCN, IVCN] + s_ * s_ * P[IVCE, IVCE],
                    P[IV, IV] + s_ * s_ * P[IVCN, IVCN] + c * c * P[IVCE, IVCE], P[IW, IW])
        ratio = max(abs(i) / math.sqrt(max(p, 0.0) + var) for i, p in zip(innov, pvar))
        self.velocity_ratio = ratio / self._vel_gate
        return self.velocity_ratio <= 1.0

    # ------------------------------------------------------------------ output

    def _position_sigma(self) -> float:
        """Semi-major axis of the horizontal 1-sigma ellipse (m)."""
        Pv = self._Pv           # floats, not numpy scalars: native arithmetic when compiled
        a: float = Pv[at(IX, IX)]
        b: float = Pv[at(IX, IY)]
        d: float = Pv[at(IY, IY)]
        q = 0.5 * (a - d)
        return math.sqrt(max(0.5 * (a + d) + math.sqrt(q * q + b * b), 0.0))

    def estimate(self) -> Estimate:
        """The state, the current and their uncertainty at the filter time. ``position_valid``
        needs a position fix; it turns False when position_sigma_m (the semi-major axis of the
        horizontal 1-sigma ellipse) passes ``position_valid_sigma_m`` and stays False (no
        flicker as DVL updates nudge the sigma about the limit) until a fix is accepted."""
        px, py, pz, psi, u, v, w, r, vcn, vce = self._x[:10]
        c = math.cos(psi)
        s = math.sin(psi)
        pos_sigma = self._position_sigma()
        p_psi: float = self._Pv[at(IPSI, IPSI)]
        hdg_sigma = math.sqrt(max(p_psi, 0.0))
        nu_r = (u - (c * vcn + s * vce), v - (-s * vcn + c * vce), w, r)
        return Estimate(
            time_s=self._t if self._t is not None else 0.0,
            state=VehicleState(eta=(px, py, pz, psi), nu=(u, v, w, r), nu_r=nu_r),
            current_ned=(vcn, vce, 0.0),
            position_sigma_m=pos_sigma,
            heading_sigma_rad=hdg_sigma,
            position_valid=(self._position_init and not self._position_lost
                            and pos_sigma <= self._valid_sigma),
            velocity_ratio=self.velocity_ratio, compass_ratio=self.compass_ratio,
        )
