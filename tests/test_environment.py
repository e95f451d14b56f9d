"""Current (mean + steps + exact Gauss-Markov) and the disturbance of Eq. 39."""
import math

import numpy as np
import pytest

from sitl.environment import CurrentConfig, CurrentStep, Disturbance, OceanCurrent


def test_scheduled_steps_and_direction():
    cfg = CurrentConfig(speed_mps=0.5, direction_rad=math.pi / 2,
                        steps=(CurrentStep(10.0, 2.0), CurrentStep(20.0, 1.0, 0.0)))
    cur = OceanCurrent(cfg)
    assert cur.advance(5.0) == pytest.approx((0.0, 0.5, 0.0), abs=1e-12)
    assert cur.advance(10.0) == pytest.approx((0.0, 2.0, 0.0), abs=1e-12)
    assert cur.advance(25.0) == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    assert cur.mean_at(15.0) == (2.0, math.pi / 2)


def _gm_series(seed, n=20000, dt=0.1):
    cfg = CurrentConfig(speed_mps=1.0, gm_mu=1.0, gm_psd=1e-5)
    cur = OceanCurrent(cfg, seed)
    return np.array([cur.advance(k * dt)[0] for k in range(1, n + 1)]) - 1.0


def test_gauss_markov_is_seeded_and_has_the_stationary_spread():
    a, b, c = _gm_series(7), _gm_series(7), _gm_series(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # Stationary std of b' + mu b = w with intensity q: sqrt(q / (2 mu)) = 2.24 mm/s.
    assert np.std(a[100:]) == pytest.approx(math.sqrt(1e-5 / 2.0), rel=0.1)
    # Correlation time 1/mu = 1 s: lag-10 autocorrelation at dt = 0.1 s is exp(-1).
    x = a[100:] - a[100:].mean()
    assert np.dot(x[:-10], x[10:]) / np.dot(x, x) == pytest.approx(math.exp(-1.0), abs=0.1)


def test_disturbance_is_eq39():
    d = Disturbance()
    assert d(0.0) == (0.0, 0.0, 0.0, 0.0)
    assert d(2.5) == pytest.approx((-10.0 * math.sin(0.5),) * 4)
