"""The true plant: RK4 against scipy, buoyancy, currents, saturation."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from autopilot.model import n_function
from sitl.plant import Plant

TAU = (30.0, -12.0, 5.0, 2.0)
V_C = (0.4, 0.3, 0.0)


def _rhs(vehicle):
    n = n_function(vehicle)
    m = vehicle.M_diag

    def f(_t, x):
        psi, nu_r = x[3], x[4:8]
        c, s = math.cos(psi), math.sin(psi)
        acc = [(TAU[i] - n(*nu_r)[i]) / m[i] for i in range(4)]
        return [c * nu_r[0] - s * nu_r[1] + V_C[0], s * nu_r[0] + c * nu_r[1] + V_C[1],
                nu_r[2], nu_r[3], *acc]
    return f


def test_rk4_matches_a_tight_reference_integration(vehicle):
    plant = Plant(vehicle, 0.001, eta0=(1.0, 2.0, 3.0, 0.5))
    for _ in range(5000):
        plant.step(TAU, (0.0,) * 4, V_C)
    ref = solve_ivp(_rhs(vehicle), (0.0, 5.0), [1.0, 2.0, 3.0, 0.5, 0, 0, 0, 0],
                    rtol=1e-11, atol=1e-12, method="DOP853")
    np.testing.assert_allclose(plant.x, ref.y[:, -1], atol=1e-7)
    assert plant.t == pytest.approx(5.0)


def test_positively_buoyant_vehicle_rises(vehicle):
    plant = Plant(vehicle, 0.001, eta0=(0.0, 0.0, 10.0, 0.0))
    for _ in range(20000):
        plant.step((0.0,) * 4, (0.0,) * 4, (0.0, 0.0, 0.0))
    # Terminal heave speed where damping balances the 12.95 N net buoyancy.
    w = plant.nu_r[2]
    assert w < 0 and (vehicle.Z_w + vehicle.Z_ww * abs(w)) * w == pytest.approx(vehicle.g_z,
                                                                                 rel=1e-3)
    assert plant.eta[2] < 10.0


def test_ground_velocity_adds_the_current(vehicle):
    plant = Plant(vehicle, 0.001, eta0=(0.0, 0.0, 0.0, math.pi / 2), nu_r0=(0.5, 0, 0, 0))
    assert plant.nu((1.0, 0.0, 0.0)) == pytest.approx((0.5, -1.0, 0.0, 0.0), abs=1e-12)


def test_saturation_clips_and_reports(vehicle):
    plant = Plant(vehicle, 0.001, tau_limit=(50.0, 50.0, 40.0, 10.0))
    plant.step((80.0, -10.0, -60.0, 3.0), (0.0,) * 4, (0.0, 0.0, 0.0))
    assert plant.tau_applied == (50.0, -10.0, -40.0, 3.0) and plant.saturated
    plant.step((1.0, 1.0, 1.0, 1.0), (0.0,) * 4, (0.0, 0.0, 0.0))
    assert not plant.saturated


def test_rejects_bad_step(vehicle):
    with pytest.raises(ValueError):
        Plant(vehicle, 0.0)


def test_surface_model_floats_with_a_small_freeboard(vehicle):
    plant = Plant(vehicle, 0.001, eta0=(0.0, 0.0, 2.0, 0.0), surface=True)
    for _ in range(30000):
        plant.step((0.0,) * 4, (0.0,) * 4, (0.0, 0.0, 0.0))
    h = vehicle.dimensions_m[2]
    # Submerged share W / B: the hull's top sits just above the water, and it stays there.
    expected = vehicle.weight_n / vehicle.buoyancy_n * h - 0.5 * h
    assert plant.eta[2] == pytest.approx(expected, abs=1e-3)
    assert abs(plant.nu_r[2]) < 1e-3
