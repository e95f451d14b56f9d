"""State estimator (DESIGN 4.2) on synthetic truth: a 4-DOF vehicle with constant velocity
through the water, a constant yaw rate and a constant current, sampled at the DESIGN 6 rates
with noise (and sensor biases) from numpy's default_rng."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import yaml

from autopilot.estimation import (ESTIMATORS, Estimator, PassThrough, load_estimator_config,
                                  make_estimator)
from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix
from autopilot.model import ssa
from config import CONFIG_DIR
from config.loader import ConfigError

G = 9.81
FIELD_NED = (0.2, 0.0, 0.4)        # gauss: 20 uT horizontal, pointing north


@dataclass
class Truth:
    """Closed-form motion: nu_r = (ur, vr, wr, r) constant, psi = psi0 + r t, current vc."""

    psi0: float = -2.0
    nu_r: tuple = (0.5, 0.1, 0.05, -0.1)
    vc: tuple = (0.3, -0.2)
    p0: tuple = (1.0, -2.0, 0.5)

    def at(self, t):
        """eta (x, y, z, psi wrapped), nu over ground, for scalar or array t."""
        ur, vr, wr, r = self.nu_r
        cn, ce = self.vc
        t = np.asarray(t, dtype=float)
        psi = self.psi0 + r * t
        c, s = np.cos(psi), np.sin(psi)
        c0, s0 = math.cos(self.psi0), math.sin(self.psi0)
        x = self.p0[0] + ur * (s - s0) / r + vr * (c - c0) / r + cn * t
        y = self.p0[1] - ur * (c - c0) / r + vr * (s - s0) / r + ce * t
        z = self.p0[2] + wr * t
        u = ur + c * cn + s * ce
        v = vr - s * cn + c * ce
        return (x, y, z, ssa_array(psi)), (u, v, np.full_like(t, wr), np.full_like(t, r))

    def specific_force(self):
        """a_body - g_body: the current adds no acceleration; f = (-r v_r, r u_r, -g)."""
        ur, vr, _, r = self.nu_r
        return (-r * vr, r * ur, -G)


def ssa_array(a):
    """model.ssa over an array."""
    return np.vectorize(ssa, otypes=[float])(a)


@dataclass
class Run:
    t: np.ndarray
    eta: np.ndarray          # truth (N, 4)
    nu: np.ndarray           # truth (N, 4)
    est_eta: np.ndarray
    est_nu: np.ndarray
    est_nu_r: np.ndarray
    est_vc: np.ndarray
    pos_sigma: np.ndarray
    hdg_sigma: np.ndarray
    valid: np.ndarray
    est_time: np.ndarray
    estimator: object = field(repr=False)


def simulate(est, duration_s=90.0, fix_until_s=math.inf, seed=7, truth=None, noise=True,
             biases=True, extra=None, bottom_until_s=math.inf):
    """Feed ``est`` the samples of ``truth`` at IMU 200 Hz (mag 50 Hz), depth 50 Hz, fixes 5 Hz,
    DVL bottom 10 Hz and water 5 Hz, on a 1 ms tick; record truth and estimate after every IMU
    tick. ``extra(tick_ms, est)`` may inject samples."""
    truth = truth or Truth()
    rng = np.random.default_rng(seed)
    n_ms = int(round(duration_s * 1000))
    ticks = np.arange(0, n_ms + 1, 5)
    t = ticks / 1000.0
    (x, y, z, psi), (u, v, w, r) = truth.at(t)
    n = len(t)
    k = 1.0 if noise else 0.0
    gb = 0.003 if biases else 0.0                         # rad/s gyro-z bias
    ab = (0.03, -0.02, 0.05) if biases else (0.0, 0.0, 0.0)   # m/s^2 accel biases
    gyro = rng.normal(0.0, 0.005, (n, 3)) * k
    gyro[:, 2] += r + gb
    f = truth.specific_force()
    acc = rng.normal(0.0, 0.05, (n, 3)) * k + np.array(f) + np.array(ab)
    c, s = np.cos(psi), np.sin(psi)
    mag = np.stack([c * FIELD_NED[0], -s * FIELD_NED[0], np.full(n, FIELD_NED[2])], axis=1)
    mag += rng.normal(0.0, 0.01, (n, 3)) * k
    depth = z + rng.normal(0.0, 0.002, n) * k
    fix = np.stack([x, y], axis=1) + rng.normal(0.0, 0.05, (n, 2)) * k
    bottom = np.stack([u, v, w], axis=1) + rng.normal(0.0, 0.02, (n, 3)) * k
    ur, vr, wr, _ = truth.nu_r
    water = np.array([ur, vr, wr]) + rng.normal(0.0, 0.03, (n, 3)) * k

    rec = np.empty((n, 21))
    for i in range(n):
        tick = int(ticks[i])
        ti = float(t[i])
        g_ = gyro[i].tolist()
        a_ = acc[i].tolist()
        m_ = tuple(mag[i].tolist()) if tick % 20 == 0 else None
        est.predict(ImuSample(ti, (g_[0], g_[1], g_[2]), (a_[0], a_[1], a_[2]), m_))
        if tick % 20 == 0:
            est.update_depth(DepthSample(ti, float(depth[i])))
        if tick % 100 == 0 and ti < bottom_until_s:
            b = bottom[i].tolist()
            est.update_dvl(DvlVelocity(ti, (b[0], b[1], b[2]), True, 0.02))
        if tick % 200 == 0:
            if ti < fix_until_s:
                est.update_position(PositionFix(ti, float(fix[i, 0]), float(fix[i, 1]), 0.05))
            wv = water[i].tolist()
            est.update_dvl(DvlVelocity(ti, (wv[0], wv[1], wv[2]), False, 0.03))
        if extra is not None:
            extra(tick, est)
        e = est.estimate()
        st = e.state
        rec[i, 0:4] = st.eta
        rec[i, 4:8] = st.nu
        rec[i, 8:12] = st.nu_r
        rec[i, 12:15] = e.current_ned
        rec[i, 15] = e.position_sigma_m
        rec[i, 16] = e.heading_sigma_rad
        rec[i, 17] = e.position_valid
        rec[i, 18] = e.time_s
    eta = np.stack([x, y, z, psi], axis=1)
    nu = np.stack([u, v, w, r], axis=1)
    return Run(t, eta, nu, rec[:, 0:4], rec[:, 4:8], rec[:, 8:12], rec[:, 12:15], rec[:, 15],
               rec[:, 16], rec[:, 17].astype(bool), rec[:, 18], est)


@pytest.fixture(scope="module")
def run():
    """90 s: position fixes for the first 30 s, then dead reckoning on the DVL and the IMU."""
    return simulate(Estimator.from_config("default"), 90.0, fix_until_s=30.0)


def _at(run, t_s):
    return int(np.searchsorted(run.t, t_s - 1e-9))


def horizontal_error(run):
    return np.hypot(run.est_eta[:, 0] - run.eta[:, 0], run.est_eta[:, 1] - run.eta[:, 1])


# ---------------------------------------------------------------- accuracy on the synthetic run

def test_position_rms_with_fixes(run):
    i0, i1 = _at(run, 5.0), _at(run, 30.0)
    err = horizontal_error(run)[i0:i1]
    rms = float(np.sqrt(np.mean(err ** 2)))
    assert rms < 0.05, rms
    depth_err = run.est_eta[i0:i1, 2] - run.eta[i0:i1, 2]
    assert float(np.sqrt(np.mean(depth_err ** 2))) < 0.005
    assert run.valid[i0:i1].all()
    assert (run.pos_sigma[i0:i1] < 0.05).all()


def test_velocities_tracked(run):
    i0 = _at(run, 5.0)
    nu_err = run.est_nu[i0:, :3] - run.nu[i0:, :3]
    assert float(np.sqrt(np.mean(nu_err ** 2))) < 0.03
    nu_r_truth = np.array(Truth().nu_r[:3])
    nu_r_err = run.est_nu_r[i0:, :3] - nu_r_truth
    assert float(np.sqrt(np.mean(nu_r_err ** 2))) < 0.04
    r_err = run.est_nu[i0:, 3] - run.nu[i0:, 3]
    assert float(np.sqrt(np.mean(r_err ** 2))) < 0.01    # gyro noise 0.005 and its bias removed


def test_current_converges(run):
    vc = np.array(Truth().vc)
    i30 = _at(run, 30.0)
    err = np.hypot(*(run.est_vc[i30:, :2] - vc).T)
    assert err.max() < 0.1, err.max()
    assert float(np.mean(err)) < 0.05
    assert np.all(run.est_vc[:, 2] == 0.0)


def test_dead_reckoning_drifts_slowly_and_sigma_grows(run):
    err = horizontal_error(run)
    i30, i60, i90 = _at(run, 30.0), _at(run, 60.0), len(run.t) - 1
    assert err[i90] < 1.0, err[i90]
    assert err[i30:].max() < 1.0
    sig = run.pos_sigma
    i40, i50 = _at(run, 40.0), _at(run, 50.0)
    assert sig[i30] < sig[i40] < sig[i50] < sig[i60] < sig[i90]   # grows without fixes
    assert sig[i90] > 3 * sig[i30 - 1]
    assert err[i90] < 4.0 * sig[i90]                  # and is honest about it
    assert run.valid[i90]                              # still within the 5 m limit


def test_heading_across_the_wrap(run):
    # psi = -2.0 - 0.1 t crosses -pi (and wraps to +pi) at about 11.4 s and 74.2 s
    psi_true = run.eta[:, 3]
    wraps = np.flatnonzero(np.abs(np.diff(psi_true)) > np.pi)
    assert len(wraps) == 2
    i0 = _at(run, 1.0)
    psi_err = ssa_array(run.est_eta[i0:, 3] - psi_true[i0:])
    assert np.abs(psi_err).max() < 0.05
    assert float(np.sqrt(np.mean(psi_err ** 2))) < 0.02
    assert np.all((run.est_eta[:, 3] >= -np.pi) & (run.est_eta[:, 3] < np.pi))
    for iw in wraps:                                   # no glitch at the crossing
        window = slice(iw - 200, iw + 200)
        assert np.abs(ssa_array(run.est_eta[window, 3] - psi_true[window])).max() < 0.05
        assert horizontal_error(run)[window].max() < 0.5
    assert (run.hdg_sigma[i0:] < 0.03).all()


def test_time_comes_from_the_samples(run):
    np.testing.assert_array_equal(run.est_time, run.t)    # the filter time is the sample time
    assert run.estimator.time_s == 90.0
    assert run.estimator.rejected == run.estimator.outliers == run.estimator.stale == 0


def test_biases_estimated(run):
    bias = run.estimator.state_vector[10:]             # b_gz, b_ax, b_ay, b_az
    np.testing.assert_allclose(bias, (0.003, 0.03, -0.02, 0.05), atol=5e-3)
    assert abs(bias[0] - 0.003) < 5e-4


# ---------------------------------------------------------------- robustness

def _good_fix_stream():
    est = Estimator.from_config()
    simulate(est, 10.0, seed=3)
    return est


def test_nan_and_inf_rejected_without_corrupting_the_state():
    est = _good_fix_stream()
    before_x, before_P = est.state_vector, est.covariance
    before = est.estimate()
    t = est.time_s
    nan, inf = math.nan, math.inf
    bad = [ImuSample(t + 0.005, (0.0, 0.0, nan), (0.0, 0.0, -G)),
           ImuSample(t + 0.005, (0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, inf, 0.4)),
           ImuSample(nan, (0.0, 0.0, 0.0), (0.0, 0.0, -G)),
           ImuSample(t + 0.005, (0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.0, 0.0, 0.4))]  # no field
    for s in bad:
        est.predict(s)
    est.update_depth(DepthSample(t + 0.005, nan))
    est.update_position(PositionFix(t + 0.005, nan, 0.0, 0.05))
    est.update_position(PositionFix(t + 0.005, 0.0, 0.0, inf))
    est.update_dvl(DvlVelocity(t + 0.005, (0.1, -inf, 0.0), True, 0.02))
    est.update_dvl(DvlVelocity(t + 0.005, (0.1, 0.0, 0.0), False, nan))
    assert est.rejected == 9
    assert est.time_s == t
    np.testing.assert_array_equal(est.state_vector, before_x)
    np.testing.assert_array_equal(est.covariance, before_P)
    assert est.estimate() == before
    # a good sample is still taken afterwards
    est.update_depth(DepthSample(t + 0.005, 1.0))
    assert est.time_s == t + 0.005 and est.rejected == 9


def test_passthrough_rejects_nan_too():
    pt = PassThrough()
    pt.update_depth(DepthSample(0.0, 2.0))
    pt.update_depth(DepthSample(0.1, math.nan))
    pt.predict(ImuSample(0.1, (0.0, 0.0, math.inf), (0.0, 0.0, -G)))
    assert pt.rejected == 2
    assert pt.estimate().state.eta[2] == 2.0 and pt.time_s == 0.0


def test_outlier_fix_is_gated_and_counted():
    def inject(tick, est):
        if tick == 8100:                      # between the regular 5 Hz fixes
            est.update_position(PositionFix(8.1, 20.0, -15.0, 0.05))
    truth = Truth()
    est = Estimator.from_config()
    r = simulate(est, 10.0, seed=4, truth=truth, extra=inject)
    assert est.outliers == 1 and est.rejected == 0
    i = _at(r, 8.1)
    assert horizontal_error(r)[i:].max() < 0.06


def test_persistent_offset_reinitialises_position():
    """A fix source that jumps for good (e.g. a new USBL origin) is gated, then taken after
    ``position_reinit_after`` consecutive rejections instead of being ignored forever."""
    est = _good_fix_stream()
    t = est.time_s
    limit = est.config.position_reinit_after
    x0 = est.estimate().state.eta[0]
    for k in range(limit):
        est.update_position(PositionFix(t + 0.2 * (k + 1), x0 + 30.0, 0.0, 0.05))
    assert est.outliers == limit
    assert est.estimate().state.eta[0] == pytest.approx(x0 + 30.0)


def test_stale_sample_applied_at_current_time():
    est = _good_fix_stream()
    t = est.time_s
    z_before = est.estimate().state.eta[2]
    est.update_depth(DepthSample(t - 0.5, z_before + 0.01))     # older than the filter
    assert est.time_s == t and est.stale == 1
    assert est.estimate().state.eta[2] > z_before               # applied, at time t
    est.update_depth(DepthSample(t + 0.002, z_before + 0.01))   # newer: propagates to it
    assert est.time_s == t + 0.002 and est.stale == 1


def test_before_any_fix_state_is_returned_but_not_valid():
    est = Estimator.from_config()
    e = est.estimate()
    assert e.position_valid is False and e.time_s == 0.0
    est.reset(5.0)
    est.predict(ImuSample(5.0, (0.0, 0.0, 0.1), (0.0, 0.0, -G), (0.0, -0.2, 0.4)))  # east
    est.predict(ImuSample(5.005, (0.0, 0.0, 0.1), (0.0, 0.0, -G)))
    e = est.estimate()
    assert e.time_s == 5.005 and not e.position_valid
    assert e.state.eta[3] == pytest.approx(math.pi / 2, abs=1e-3)
    assert e.heading_sigma_rad < 0.1
    est.update_position(PositionFix(5.01, 3.0, 4.0, 0.5))
    e = est.estimate()
    assert e.position_valid and e.state.eta[:2] == pytest.approx((3.0, 4.0))
    assert e.position_sigma_m == pytest.approx(0.5, rel=1e-3)


def test_position_invalid_past_the_sigma_limit(tmp_path):
    data = yaml.safe_load((CONFIG_DIR / "estimator" / "default.yaml").read_text())
    data["position_valid_sigma_m"] = 0.03
    path = tmp_path / "tight.yaml"
    path.write_text(yaml.safe_dump(data))
    r = simulate(Estimator.from_config(str(path)), 60.0, fix_until_s=30.0, seed=5)
    assert not r.valid[0] and r.pos_sigma[0] == pytest.approx(0.05)   # the first fix's sigma
    i2, i30 = _at(r, 2.0), _at(r, 30.0)
    assert r.valid[i2:i30].all()                      # filtered below the limit
    assert not r.valid[-1] and r.pos_sigma[-1] > 0.03
    flips = i30 + np.flatnonzero(np.diff(r.valid[i30:].astype(int)))
    assert len(flips) == 1                           # then invalid once sigma crosses the limit
    assert r.pos_sigma[flips[0]] <= 0.03 < r.pos_sigma[flips[0] + 1]


def test_without_fixes_or_bottom_track_position_goes_invalid():
    """Water track only: the current (hence the ground velocity) is held only by the IMU, so
    the position sigma grows quickly and crosses the default 5 m limit."""
    r = simulate(Estimator.from_config(), 150.0, fix_until_s=10.0, bottom_until_s=10.0, seed=6)
    i10 = _at(r, 10.0)
    assert r.valid[:i10].all()
    assert not r.valid[-1] and r.pos_sigma[-1] > 5.0
    assert horizontal_error(r)[-1] < 3.0 * r.pos_sigma[-1]


def test_same_inputs_same_outputs():
    a = simulate(Estimator.from_config(), 8.0, fix_until_s=4.0, seed=11)
    b = simulate(Estimator.from_config(), 8.0, fix_until_s=4.0, seed=11)
    np.testing.assert_array_equal(a.est_eta, b.est_eta)
    np.testing.assert_array_equal(a.est_vc, b.est_vc)
    np.testing.assert_array_equal(a.pos_sigma, b.pos_sigma)
    np.testing.assert_array_equal(a.estimator.covariance, b.estimator.covariance)
    # reset returns to the same prior: a rerun on the same object repeats itself
    a.estimator.reset()
    c = simulate(a.estimator, 8.0, fix_until_s=4.0, seed=11)
    np.testing.assert_array_equal(c.est_eta, b.est_eta)


# ---------------------------------------------------------------- pass-through

def test_passthrough_is_exact():
    truth = Truth()
    r = simulate(PassThrough(), 20.0, noise=False, biases=False, truth=truth)
    # mag 50 Hz, fixes 5 Hz: compare where every sensor has just reported
    idx = np.flatnonzero(np.isclose(np.round(r.t * 1000) % 200, 0))
    np.testing.assert_allclose(r.est_eta[idx, :3], r.eta[idx, :3], atol=1e-12)
    np.testing.assert_allclose(ssa_array(r.est_eta[idx, 3] - r.eta[idx, 3]), 0.0, atol=1e-12)
    np.testing.assert_allclose(r.est_nu[idx], r.nu[idx], atol=1e-12)
    np.testing.assert_allclose(r.est_nu_r[idx, :3], np.tile(truth.nu_r[:3], (len(idx), 1)),
                               atol=1e-12)
    np.testing.assert_allclose(r.est_nu_r[:, 3], r.nu[:, 3], atol=1e-12)   # r from the gyro
    np.testing.assert_allclose(r.est_vc[idx, :2], np.tile(truth.vc, (len(idx), 1)), atol=1e-12)
    assert r.valid.all() and (r.pos_sigma == 0.0).all()


def test_passthrough_without_water_track_sees_no_current():
    pt = PassThrough()
    pt.update_dvl(DvlVelocity(0.0, (0.4, 0.1, 0.0), True, 0.0))
    e = pt.estimate()
    assert e.state.nu_r[:3] == (0.4, 0.1, 0.0) and e.current_ned == (0.0, 0.0, 0.0)
    assert not e.position_valid


# ---------------------------------------------------------------- factory and config

def test_make_estimator():
    assert ESTIMATORS == ("ekf", "passthrough")
    assert isinstance(make_estimator("ekf"), Estimator)
    assert isinstance(make_estimator("passthrough"), PassThrough)
    with pytest.raises(ValueError, match="unknown estimator"):
        make_estimator("ukf")


def test_config_errors_name_file_and_key(tmp_path):
    data = yaml.safe_load((CONFIG_DIR / "estimator" / "default.yaml").read_text())
    del data["process"]["gyro_noise_density"]
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(data))
    missing = r"broken\.yaml: key 'process\.gyro_noise_density' is missing"
    with pytest.raises(ConfigError, match=missing):
        load_estimator_config(str(path))
    data["process"]["gyro_noise_density"] = "lots"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="must be a number"):
        Estimator.from_config(str(path))
    with pytest.raises(ConfigError, match="no estimator config named 'nope'"):
        Estimator.from_config("nope")


# ---------------------------------------------------------------- cost

def test_cost_per_iteration_is_small():
    """A loose guard (the real budget is 60 us median; see autopilot/estimation/bench.py)."""
    est = Estimator.from_config()
    simulate(est, 1.0, seed=2)
    t0 = est.time_s
    costs = []
    for i in range(2000):
        t = t0 + 0.005 * (i + 1)
        mag = (0.2, 0.0, 0.4) if i % 4 == 0 else None
        start = time.perf_counter()
        est.predict(ImuSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, -G), mag))
        if i % 4 == 0:
            est.update_depth(DepthSample(t, 0.5))
        if i % 20 == 0:
            est.update_dvl(DvlVelocity(t, (0.0, 0.0, 0.0), True, 0.02))
        est.estimate()
        costs.append(time.perf_counter() - start)
    assert float(np.median(costs)) < 300e-6
