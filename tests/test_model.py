"""Vehicle model, paper Eq. 4-9."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.model import C, D, J, J_dot, J_T_apply, J_apply, M, g, n_function

speeds = st.floats(-5.0, 5.0, allow_nan=False)
angles = st.floats(-10.0, 10.0, allow_nan=False)


def test_lingrui_parameters_as_read_in_design(vehicle):
    assert vehicle.M_diag == pytest.approx((37.25, 40.22, 52.73, 6.218))
    assert vehicle.buoyancy_n == pytest.approx(209.15, abs=0.01)
    # Positively buoyant: g on the left of Eq. 5 is +12.95 N in z (down), so it floats up.
    assert g(vehicle)[2] == pytest.approx(12.95, abs=0.01)


@settings(max_examples=200, deadline=None)
@given(u=speeds, v=speeds, w=speeds, r=speeds)
def test_coriolis_is_skew_symmetric(vehicle, u, v, w, r):
    Cm = C(vehicle, (u, v, w, r))
    np.testing.assert_allclose(Cm, -Cm.T, atol=1e-12)
    nu = np.array([u, v, w, r])
    assert abs(nu @ Cm @ nu) < 1e-9 * (1 + nu @ nu)   # C does no work


@settings(max_examples=200, deadline=None)
@given(u=speeds, v=speeds, w=speeds, r=speeds)
def test_damping_is_positive_definite(vehicle, u, v, w, r):
    Dm = D(vehicle, (u, v, w, r))
    assert np.all(np.linalg.eigvalsh(0.5 * (Dm + Dm.T)) > 0.0)


@settings(max_examples=100, deadline=None)
@given(psi=angles)
def test_J_is_orthogonal_and_its_transpose_inverts_it(psi):
    Jm = J(psi)
    np.testing.assert_allclose(Jm.T @ Jm, np.eye(4), atol=1e-12)
    a = (0.3, -1.2, 0.5, 0.1)
    c, s = math.cos(psi), math.sin(psi)
    np.testing.assert_allclose(J_apply(c, s, a), Jm @ a, atol=1e-12)
    np.testing.assert_allclose(J_T_apply(c, s, J_apply(c, s, a)), a, atol=1e-12)


def test_J_dot_is_the_time_derivative_of_J():
    psi, r, h = 0.7, 0.3, 1e-6
    numeric = (J(psi + r * h) - J(psi - r * h)) / (2 * h)
    np.testing.assert_allclose(J_dot(psi, r), numeric, atol=1e-8)


@settings(max_examples=200, deadline=None)
@given(u=speeds, v=speeds, w=speeds, r=speeds)
def test_scalar_form_equals_the_matrices(vehicle, u, v, w, r):
    nu = np.array([u, v, w, r])
    expected = C(vehicle, nu) @ nu + D(vehicle, nu) @ nu + g(vehicle)
    np.testing.assert_allclose(n_function(vehicle)(u, v, w, r), expected, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.diag(M(vehicle)), vehicle.M_diag)


def test_scaled_copy_for_model_mismatch(vehicle):
    heavy = vehicle.scaled({"X_u": 1.5, "mass_kg": 1.1})
    assert heavy.X_u == pytest.approx(1.5 * vehicle.X_u)
    assert heavy.m11 == pytest.approx(1.1 * vehicle.mass_kg - vehicle.X_udot)
    with pytest.raises(ValueError, match="X_typo"):
        vehicle.scaled({"X_typo": 2.0})
