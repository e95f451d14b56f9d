"""Simulated thrusters: steady curve, exact first-order lag, tau = B f, bad commands."""
import dataclasses
import math

import numpy as np
import pytest

from autopilot.model import load_frame
from sitl.thrusters import RPM_AT_FULL_THRUST, ThrusterArray


@pytest.fixture(scope="module")
def frame():
    return load_frame("vectored6")


def _without_lag(frame):
    thrusters = tuple(
        dataclasses.replace(t, curve=dataclasses.replace(t.curve, time_constant_s=0.0))
        for t in frame.thrusters)
    return dataclasses.replace(frame, thrusters=thrusters)


def test_curve_round_trip_and_no_lag_gives_the_steady_thrust(frame):
    curve = frame.thrusters[0].curve
    for command in (-1.0, -0.6, -0.2, 0.05, 0.3, 0.77, 1.0):
        assert curve.command(curve.thrust_n(command)) == pytest.approx(command, abs=1e-12)
    for thrust in (-40.0, -12.5, 0.0, 3.0, 25.0, 51.0):
        assert curve.thrust_n(curve.command(thrust)) == pytest.approx(thrust, abs=1e-9)
    assert curve.thrust_n(0.03) == 0.0                       # inside the 0.04 deadband
    array = ThrusterArray(_without_lag(frame))
    commands = (0.3, -0.6, 1.0, -1.0, 0.02, 0.77)
    array.step(commands, 0.001)
    assert array.thrust_n == tuple(curve.thrust_n(c) for c in commands)


def test_lag_reaches_63_percent_at_one_time_constant(frame):
    array = ThrusterArray(frame)
    T = frame.thrusters[0].curve.time_constant_s
    assert T == 0.1
    commands = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for _ in range(100):                                     # 100 x 1 ms = T
        array.step(commands, 0.001)
    assert array.thrust_n[0] == pytest.approx(51.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    # Exact discretisation: the step size does not change the response.
    coarse = ThrusterArray(frame)
    for _ in range(4):
        coarse.step(commands, 0.025)
    assert coarse.thrust_n[0] == pytest.approx(array.thrust_n[0], rel=1e-12)
    # Monotone approach from below, never past the steady value.
    for _ in range(2000):
        array.step(commands, 0.001)
    assert 50.99 < array.thrust_n[0] <= 51.0


def test_tau_is_B_times_thrust(frame):
    array = ThrusterArray(frame)
    B = frame.B
    commands = (0.8, -0.4, 0.25, -0.9, 0.6, -0.1)
    for _ in range(30):
        tau = array.step(commands, 0.001)
        np.testing.assert_allclose(tau, B @ np.array(array.thrust_n), rtol=0, atol=1e-12)
    # Settled (a 10 s step decays the lag by exp(-100)): four equal horizontal commands give
    # pure surge 4 cos(45 deg) F, the two verticals pure heave.
    c = 0.5
    F = frame.thrusters[0].curve.thrust_n(c)
    tau = array.step((c, c, c, c, c, c), 10.0)
    assert tau == pytest.approx((2.0 * math.sqrt(2.0) * F, 0.0, 2.0 * F, 0.0), abs=1e-9)
    # Yaw couple: front-right and rear-left against the other two.
    tau = array.step((-c, c, -c, c, 0.0, 0.0), 10.0)
    R = frame.thrusters[0].curve.thrust_n(-c)
    lever = (0.15 + 0.11) / math.sqrt(2.0)
    assert tau[3] == pytest.approx(2.0 * lever * (F - R), rel=1e-6)
    assert tau[2] == pytest.approx(0.0, abs=1e-12)


def test_nan_and_out_of_range_commands(frame):
    array = ThrusterArray(_without_lag(frame))
    array.step((float("nan"), 2.0, -3.0, float("inf"), -float("inf"), 0.5), 0.001)
    assert array.commands == (0.0, 1.0, -1.0, 1.0, -1.0, 0.5)
    curve = frame.thrusters[0].curve
    assert array.thrust_n == (0.0, 51.0, -40.0, 51.0, -40.0, curve.thrust_n(0.5))
    assert all(math.isfinite(x) for x in array.tau)
    array.step(np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), 0.001)     # numpy in, floats out
    assert all(type(f) is float for f in array.thrust_n)
    with pytest.raises(ValueError, match="expected 6 thruster commands"):
        array.step((0.0,) * 5, 0.001)
    with pytest.raises(ValueError, match="dt"):
        ThrusterArray(frame).step((0.0,) * 6, -0.001)


def test_rpm_estimate_and_reset(frame):
    array = ThrusterArray(_without_lag(frame))
    fwd_quarter = frame.thrusters[0].curve.command(51.0 / 4.0)
    array.step((1.0, -1.0, 0.0, fwd_quarter, 0.0, 0.0), 0.001)
    rpm = array.rpm
    assert rpm[0] == pytest.approx(RPM_AT_FULL_THRUST)
    assert rpm[1] == pytest.approx(-RPM_AT_FULL_THRUST)
    assert rpm[2] == 0.0
    assert rpm[3] == pytest.approx(RPM_AT_FULL_THRUST / 2.0)
    array.reset()
    assert array.thrust_n == (0.0,) * 6 and array.tau == (0.0,) * 4 and array.rpm == (0.0,) * 6
    # After a reset the same command is evaluated again, not skipped as unchanged.
    array.step((1.0, -1.0, 0.0, fwd_quarter, 0.0, 0.0), 0.001)
    assert array.thrust_n[0] == 51.0
