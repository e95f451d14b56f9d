"""Each controller converges on the helix from the paper's initial offset (in-process loop)."""
import dataclasses
import math

import numpy as np
import pytest

from autopilot.control import CONTROLLERS, make_controller
from autopilot.guidance.trajectory import Helix
from autopilot.messages import VehicleState
from benchmarks.closed_loop import simulate
from sitl.metrics import position_error_m
from sitl.scenario import load_scenario

# Largest 3-D error allowed from 5 s to 10 s, current off (it steps on at 30 s).
BOUND_AFTER_5S_M = {"SMC": 0.02, "SMC-water": 0.02, "DSMC": 0.003, "OSMC": 0.003, "PID": 0.03}


@pytest.fixture(scope="module")
def helix_10s():
    return dataclasses.replace(load_scenario("paper_helix"), duration_s=10.0)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_converges_on_helix_from_paper_offset(helix_10s, name):
    log = simulate(helix_10s, name)
    e = position_error_m(log.cols("x_d", "y_d", "z_d"), log.cols("x", "y", "z"))
    assert e[0] == pytest.approx(math.hypot(0.2, 0.2))
    late = e[log["t"] >= 5.0]
    assert late.max() < BOUND_AFTER_5S_M[name]
    assert np.all(np.isfinite(log.data))


def test_osmc_observer_finds_the_case1_current_and_keeps_tracking():
    scenario = load_scenario("paper_helix")
    log = simulate(scenario, "OSMC")
    end = log["t"] >= 50.0
    assert np.abs(log["vch_n"][end] - log["vc_n"][end]).max() < 0.02
    assert abs(log["vch_n"][-1] - 1.0) < 0.02
    m = log.metrics(scenario.current_on_s)
    assert m.overshoot_m < 0.0127 and m.rmse_m < 0.012


@pytest.mark.parametrize("name", ["DSMC", "OSMC"])
def test_adaptive_term_learns_tau_d(vehicle, gains, helix_10s, name):
    """chi' = Psi s_v converges to -tau_d (erratum 8.7). With the paper's Gamma/theta = 1e5 the
    switching term absorbs tau_d and chi moves on a ~5000 s scale, so weaken the switching.
    Heave and yaw only: in surge and sway the inner integral of the body-frame v_e, accumulated
    while closing the initial offset, rotates with the vehicle and chi carries part of it."""
    soft = dataclasses.replace(gains, dsmc=dataclasses.replace(gains.dsmc, Gamma=(10.0,) * 4,
                                                               theta=1.0))
    ctrl = make_controller(name, vehicle, soft)
    simulate(dataclasses.replace(helix_10s, duration_s=20.0), name, ctrl)
    tau_d = helix_10s.disturbance(20.0)
    assert ctrl.tau_d_estimate[2:] == pytest.approx(tau_d[2:], abs=1.5)


def test_reset_clears_integrators_and_clock(vehicle, gains):
    ctrl = make_controller("OSMC", vehicle, gains)
    ref = Helix()
    state = VehicleState((0.2, 0.8, 0.0, 0.0), (0.0,) * 4, (0.0,) * 4)
    first = ctrl.step(0.0, ref(0.0), state)
    for k in range(1, 50):
        ctrl.step(k * 1e-3, ref(k * 1e-3), state)
    assert any(abs(x) > 0 for x in ctrl.int_eta_e)
    ctrl.reset()
    assert ctrl.int_eta_e == [0.0] * 4 and ctrl.chi == [0.0] * 4
    assert ctrl.step(0.0, ref(0.0), state) == pytest.approx(first)


def test_unknown_controller_name(vehicle, gains):
    with pytest.raises(ValueError, match="choose from"):
        make_controller("LQR", vehicle, gains)
