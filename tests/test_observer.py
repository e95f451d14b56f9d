"""Ocean-current observer, Eq. 38: the estimate error decays as exp(-alpha t)."""
import math

import pytest

from autopilot.control.observer import CurrentObserver
from autopilot.model import J_apply, ssa

V_C = (0.7, -0.4, 0.1, 0.0)   # constant current, NED


def _run(observer, duration_s, dt=1e-3, wrap_heading=False):
    """Move the vehicle with eta' = J nu_r + v_c (Eq. 12), observe, return (t, error) samples."""
    eta = [0.3, -0.2, 1.0, 2.9]
    out = []
    for k in range(int(round(duration_s / dt)) + 1):
        t = k * dt
        nu_r = (0.5 * math.cos(t), 0.2, 0.1 * math.sin(t), 0.3)
        c, s = math.cos(eta[3]), math.sin(eta[3])
        j_nu_r = J_apply(c, s, nu_r)
        shown = (*eta[:3], ssa(eta[3]) if wrap_heading else eta[3])
        vc_hat, _ = observer.update(dt if k else 0.0, shown, j_nu_r, j_nu_r)
        out.append((t, math.dist(vc_hat, V_C)))
        eta = [eta[i] + dt * (j_nu_r[i] + V_C[i]) for i in range(4)]
    return out


@pytest.mark.parametrize("alpha", [1.0, 3.0])
def test_error_decays_exponentially(alpha):
    samples = _run(CurrentObserver(alpha), 2.0)
    e0 = samples[0][1]
    assert e0 == pytest.approx(math.dist(V_C, (0, 0, 0, 0)))   # zero initial estimate
    for t, err in samples[100::100]:
        assert err == pytest.approx(e0 * math.exp(-alpha * t), rel=0.01)


def test_wrapped_heading_does_not_look_like_a_current():
    plain = _run(CurrentObserver(3.0), 1.5)
    wrapped = _run(CurrentObserver(3.0), 1.5, wrap_heading=True)   # psi crosses +pi
    assert wrapped[-1][1] == pytest.approx(plain[-1][1], abs=1e-9)


def test_paper_zero_omega_start_begins_with_a_fake_current():
    obs = CurrentObserver(3.0, zero_omega_start=True)
    vc_hat, _ = obs.update(0.0, (0.2, 0.8, 0.0, 0.0), (0, 0, 0, 0), (0, 0, 0, 0))
    assert vc_hat == pytest.approx((0.6, 2.4, 0.0, 0.0))   # alpha * eta(0), erratum 8.8


def test_rejects_non_positive_alpha():
    with pytest.raises(ValueError):
        CurrentObserver(0.0)
