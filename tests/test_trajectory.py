"""Reference trajectories: analytic derivatives, continuity, the comb's shape (erratum 8.9)."""
import math

import numpy as np
import pytest

from autopilot.guidance.trajectory import Comb, Helix, make_reference

COMB_BREAKS = (10.0, 30.0, 50.0, 70.0, 90.0, 110.0, 130.0)


def _check_derivatives(ref, times, h=1e-5):
    for t in times:
        r0, rm, rp = ref(t), ref(t - h), ref(t + h)
        np.testing.assert_allclose(r0.deta_d, (np.subtract(rp.eta_d, rm.eta_d)) / (2 * h),
                                   atol=1e-6)
        np.testing.assert_allclose(r0.ddeta_d, (np.subtract(rp.deta_d, rm.deta_d)) / (2 * h),
                                   atol=1e-5)


def test_helix_is_eq41():
    r = Helix()(10.0)
    w = 0.05 * math.pi
    assert r.eta_d == pytest.approx((math.sin(10 * w), math.cos(10 * w), 1.0, 10 * w))
    _check_derivatives(Helix(), np.linspace(0.5, 59.5, 37))


def test_comb_derivatives_between_breakpoints():
    times = [t for t in np.linspace(0.3, 149.0, 301)
             if all(abs(t - b) > 1e-3 for b in COMB_BREAKS)]
    _check_derivatives(Comb(), times)


@pytest.mark.parametrize("t_break", COMB_BREAKS)
def test_comb_position_is_continuous(t_break):
    comb = Comb()
    np.testing.assert_allclose(comb(t_break - 1e-9).eta_d, comb(t_break).eta_d, atol=1e-6)


def test_comb_waypoints_and_surface():
    comb = Comb()
    assert comb(30.0).eta_d == pytest.approx((0.0, 1.0, 6.0, 0.0))
    assert comb(90.0).eta_d == pytest.approx((0.0, 3.0, comb(90.0).eta_d[2], math.pi))
    assert comb(130.0).eta_d[:2] == pytest.approx((4.0, 5.0))
    assert comb.z_end == pytest.approx(6.951, abs=1e-3)
    assert comb.surface_time_s == pytest.approx(149.86, abs=0.01)
    assert comb(160.0).eta_d[2] == 0.0


def test_make_reference_by_name():
    assert isinstance(make_reference("comb"), Comb)
    with pytest.raises(ValueError, match="helix"):
        make_reference("figure8")
