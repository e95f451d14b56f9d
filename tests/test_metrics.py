"""Metric definitions of erratum 8.11 on hand-made error series."""
import numpy as np
import pytest

from sitl.metrics import (mae_m, overshoot_m, position_error_m, rmse_m, tracking_metrics,
                          transient_s)

t = np.arange(0.0, 10.0, 0.5)   # 20 samples


def test_error_is_3d_distance():
    e = position_error_m(np.array([[3.0, 4.0, 12.0]]), np.zeros((1, 3)))
    assert e[0] == pytest.approx(13.0)


def test_overshoot_counts_only_after_the_step():
    e = np.where(t < 5.0, 0.5, 0.02)
    e[12] = 0.07
    assert overshoot_m(t, e, 5.0) == pytest.approx(0.07)


def test_transient_is_time_until_error_stays_in_band():
    e = np.full_like(t, 0.005)
    assert transient_s(t, e, 5.0) == 0.0                 # never leaves the band
    e[(t >= 5.0) & (t < 6.5)] = 0.03                    # out at 5.0, 5.5, 6.0; back at 6.5
    assert transient_s(t, e, 5.0) == pytest.approx(1.5)
    e[t == 8.0] = 0.02                                  # leaves again later
    assert transient_s(t, e, 5.0) == pytest.approx(3.5)
    e[-1] = 0.5                                         # out at the last sample: not settled
    assert transient_s(t, e, 5.0) is None


def test_mae_and_rmse():
    e = np.array([0.0, 3.0, 4.0, 0.0])
    assert mae_m(e) == pytest.approx(1.75)
    assert rmse_m(e) == pytest.approx(2.5)


def test_tracking_metrics_bundle():
    p_d = np.zeros((len(t), 3))
    p = np.zeros((len(t), 3))
    p[:, 0] = 0.002
    p[14, 2] = 0.05
    m = tracking_metrics(t, p_d, p, 5.0)
    assert m.overshoot_m == pytest.approx(np.hypot(0.002, 0.05))
    assert m.transient_s == pytest.approx(7.5 - 5.0)
    assert m.rmse_m > m.mae_m > 0
