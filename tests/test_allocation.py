"""Thrust allocation (DESIGN 4.5): tau = B f within the thruster limits, f -> command."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.allocation import Allocation, Allocator
from autopilot.model import load_frame

KINDS = [("pinv", "priority"), ("pinv", "uniform"), ("lsq", "priority")]
IDS = ["pinv-priority", "pinv-uniform", "lsq"]
FEASIBLE = [(50.0, 20.0, 30.0, 5.0), (-60.0, 0.0, -40.0, 0.0), (0.0, -70.0, 10.0, -8.0),
            (0.0, 0.0, 0.0, 0.0), (120.0, 0.0, 0.0, 0.0), (10.0, 10.0, -60.0, 20.0)]


@pytest.fixture(scope="module")
def v6():
    return load_frame("vectored6")


@pytest.fixture(scope="module")
def allocators(v6):
    return {kind: Allocator(v6, kind[0], desaturation=kind[1]) for kind in KINDS}


def angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    ua, ub = a / np.linalg.norm(a), b / np.linalg.norm(b)
    return 2.0 * math.atan2(np.linalg.norm(ua - ub), np.linalg.norm(ua + ub))


def random_demands(count: int, scale: float, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(count, 4))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    reach = np.array([144.0, 113.0, 102.0, 29.4])
    return reach * u * rng.uniform(0.0, scale, size=(count, 1))


def check_bounds(frame, a: Allocation) -> None:
    for x, t in zip(a.thrust_n, frame.thrusters):
        assert -t.curve.max_reverse_n <= x <= t.curve.max_forward_n
    assert all(-1.0 <= c <= 1.0 for c in a.commands)
    np.testing.assert_allclose(frame.B @ np.array(a.thrust_n), a.tau_achieved, atol=1e-9)


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
@pytest.mark.parametrize("tau", FEASIBLE)
def test_feasible_demand_is_reproduced_exactly(v6, allocators, kind, tau):
    a = allocators[kind].allocate(tau)
    assert not a.saturated
    assert a.tau_achieved == pytest.approx(tau, abs=1e-6)
    assert isinstance(a, Allocation) and len(a.thrust_n) == len(a.commands) == 6
    check_bounds(v6, a)


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
def test_bounds_and_saturated_flag_over_random_demands(v6, allocators, kind):
    alloc = allocators[kind]
    for tau in random_demands(150, 2.5):
        a = alloc.allocate(tuple(tau))
        check_bounds(v6, a)
        missed = np.abs(np.array(a.tau_achieved) - tau).max()
        assert a.saturated == (missed > 1e-6), (tau, missed)


@settings(max_examples=60, deadline=None)
@given(tau=st.tuples(*[st.floats(-1e4, 1e4, allow_nan=False)] * 4))
def test_bounds_hold_for_any_finite_demand(v6, allocators, tau):
    for kind in KINDS[:2]:
        check_bounds(v6, allocators[kind].allocate(tau))


def test_pinv_reaches_what_lsq_reaches_with_the_same_least_thrust(allocators):
    """The null-space step makes pinv reach the whole attainable set on vectored6 (its
    redundancy is one direction per thruster group), with lsq's least-|f| solution."""
    lsq = allocators[("lsq", "priority")]
    counts = {False: 0, True: 0}
    for tau in random_demands(200, 1.6, seed=11):
        ref = lsq.allocate(tuple(tau))
        counts[ref.saturated] += 1
        for kind in KINDS[:2]:
            a = allocators[kind].allocate(tuple(tau))
            assert a.saturated == ref.saturated
            if not ref.saturated:
                np.testing.assert_allclose(a.thrust_n, ref.thrust_n, atol=1e-6)
    assert min(counts.values()) > 40          # both kinds of demand were exercised


def test_saturated_surge_gives_the_frame_maximum(v6, allocators):
    full = 4 * 0.7071 / math.hypot(0.7071, 0.7071) * 51.0      # 144.25 N
    for kind in KINDS:
        a = allocators[kind].allocate((300.0, 0.0, 0.0, 0.0))
        assert a.saturated
        assert a.tau_achieved == pytest.approx((full, 0.0, 0.0, 0.0), abs=1e-6)
        check_bounds(v6, a)


def test_uniform_scaling_keeps_the_direction(v6, allocators):
    alloc = allocators[("pinv", "uniform")]
    saturated = 0
    for tau in random_demands(200, 3.0, seed=5):
        a = alloc.allocate(tuple(tau))
        if a.saturated:
            saturated += 1
            assert angle(tau, a.tau_achieved) < 1e-6
            assert np.linalg.norm(a.tau_achieved) < np.linalg.norm(tau)
    assert saturated > 100


def test_priority_keeps_heave_and_yaw_and_the_course(allocators):
    alloc = allocators[("pinv", "priority")]
    tau = (300.0, 120.0, 60.0, 10.0)             # surge and sway far beyond reach
    a = alloc.allocate(tau)
    X, Y, Z, N = a.tau_achieved
    assert a.saturated
    assert (Z, N) == pytest.approx((60.0, 10.0), abs=1e-9)
    assert Y / X == pytest.approx(120.0 / 300.0, rel=1e-9)
    uniform = allocators[("pinv", "uniform")].allocate(tau)
    assert uniform.tau_achieved[2] < 59.0        # uniform scaling gives up depth here
    # Heave beyond the two vertical thrusters: heave saturates alone, the rest is whole.
    b = alloc.allocate((20.0, 10.0, 150.0, 3.0))
    assert b.saturated
    assert b.tau_achieved == pytest.approx((20.0, 10.0, 102.0, 3.0), abs=1e-9)


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
def test_commands_round_trip_through_the_curve(v6, allocators, kind):
    for tau in list(FEASIBLE) + [tuple(t) for t in random_demands(40, 2.0, seed=8)]:
        a = allocators[kind].allocate(tau)
        for t, f, c in zip(v6.thrusters, a.thrust_n, a.commands):
            assert c == t.curve.command(f)
            assert t.curve.thrust_n(c) == pytest.approx(f, abs=1e-9)


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
def test_direct4_gives_the_exact_tau(kind):
    alloc = Allocator(load_frame("direct4"), kind[0], desaturation=kind[1])
    for tau in [(500.0, -300.0, 200.0, 80.0), (-1e3, 2e3, -5e2, -3e2), (1.0, 0.0, 0.0, -1.0)]:
        a = alloc.allocate(tau)
        assert not a.saturated
        assert a.tau_achieved == pytest.approx(tau, abs=1e-6)
        # yaw thruster on a 1 m lever: N newtons, and the sway thruster cancels its sway push
        assert a.thrust_n[3] == pytest.approx(tau[3], abs=1e-9)
        assert a.thrust_n[1] == pytest.approx(tau[1] - tau[3], abs=1e-9)


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
@pytest.mark.parametrize("failed", [0, 3, 4])
def test_a_failed_thruster_still_holds_a_moderate_demand(v6, kind, failed):
    alloc = Allocator(v6, kind[0], desaturation=kind[1])
    tau = (40.0, 15.0, 25.0, 4.0)
    healthy = [True] * 6
    healthy[failed] = False
    alloc.set_healthy(healthy)
    assert alloc.healthy == tuple(healthy)
    a = alloc.allocate(tau)
    assert not a.saturated
    assert a.tau_achieved == pytest.approx(tau, abs=1e-6)
    assert a.thrust_n[failed] == 0.0 and a.commands[failed] == 0.0
    check_bounds(v6, a)
    # ... with less reach than all six: pure surge now tops out lower
    assert alloc.allocate((140.0, 0.0, 0.0, 0.0)).saturated == (failed < 4)
    alloc.set_healthy(None)
    assert alloc.allocate((140.0, 0.0, 0.0, 0.0)).saturated is False


def test_failed_thruster_at_construction_and_lost_degree_of_freedom(v6):
    for method in ("pinv", "lsq"):
        alloc = Allocator(v6, method, healthy=[True, True, True, True, False, False])
        a = alloc.allocate((30.0, 10.0, 20.0, 2.0))        # heave is out of reach
        assert a.saturated
        assert a.tau_achieved == pytest.approx((30.0, 10.0, 0.0, 2.0), abs=1e-6)
        assert a.thrust_n[4:] == (0.0, 0.0)
        none = Allocator(v6, method, healthy=[False] * 6)
        assert none.allocate((1.0, 0.0, 0.0, 0.0)).saturated
        assert none.allocate((0.0, 0.0, 0.0, 0.0)).commands == (0.0,) * 6


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
@pytest.mark.parametrize("bad", [(math.nan, 0.0, 0.0, 0.0), (0.0, math.inf, 0.0, 0.0),
                                 (10.0, 0.0, -math.inf, math.nan)])
def test_non_finite_demand_gives_the_safe_state(v6, kind, bad):
    a = Allocator(v6, kind[0], desaturation=kind[1]).allocate(bad)
    assert a.commands == (0.0,) * 6 and a.thrust_n == (0.0,) * 6
    assert a.tau_achieved == (0.0, 0.0, 0.0, 0.0)
    assert a.saturated


def test_bad_arguments_are_refused(v6):
    with pytest.raises(ValueError, match="method"):
        Allocator(v6, "qp")
    with pytest.raises(ValueError, match="desaturation"):
        Allocator(v6, desaturation="clip")
    with pytest.raises(ValueError, match="healthy"):
        Allocator(v6, healthy=[True] * 5)
    alloc = Allocator(v6)
    with pytest.raises(ValueError, match="healthy"):
        alloc.set_healthy([True] * 7)
    with pytest.raises(ValueError):
        alloc.allocate((1.0, 2.0, 3.0))


def test_null_space_shift_reaches_what_the_min_norm_solution_cannot(v6, allocators):
    tau = (-14.2, -27.4, 7.1, -24.6)
    f0 = np.linalg.pinv(v6.B) @ np.array(tau)
    assert f0.min() < -40.0                      # B+ tau alone breaks a reverse limit
    for kind in KINDS:
        a = allocators[kind].allocate(tau)
        assert not a.saturated
        assert a.tau_achieved == pytest.approx(tau, abs=1e-6)
        check_bounds(v6, a)
        assert allocators[kind].allocate(tau) == a          # pure: same demand, same answer
