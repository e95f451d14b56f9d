"""Dubins paths (NED convention: R increases psi) and the DubinsLegs 3-D mission reference."""
import math
import random
import time

import numpy as np
import pytest

from autopilot.guidance.dubins import TURN_SIGN, WORDS, DubinsPath, all_words
from autopilot.guidance.dubins_legs import DubinsLegs

PI = math.pi
MIRROR = str.maketrans("LR", "RL")


def _build(word, lengths, rho, start=(0.0, 0.0, 0.0)):
    """End pose after flying ``word`` with the given segment lengths (m), by small Euler-free
    steps of the unicycle x' = cos psi, y' = sin psi, psi' = kappa (exact arcs)."""
    x, y, p = start
    for kind, length in zip(word, lengths):
        k = TURN_SIGN[kind] / rho
        for _ in range(1000):
            ds = length / 1000
            if k == 0.0:
                x, y = x + math.cos(p) * ds, y + math.sin(p) * ds
            else:
                p1 = p + k * ds
                x, y = x + (math.sin(p1) - math.sin(p)) / k, y - (math.cos(p1) - math.cos(p)) / k
                p = p1
    return x, y, p


def _first_turn(path):
    return next(kind for kind, length in path.segments if length > 1e-9)


def _pose_error(a, b):
    return max(abs(a[0] - b[0]), abs(a[1] - b[1])), abs(math.remainder(a[2] - b[2], 2 * PI))


def _dense(path, n=20001):
    s = np.linspace(0.0, path.length_m, n)
    return s, np.array([path.sample(v) for v in s])


def _random_pairs(n, seed=7):
    rng = random.Random(seed)
    for _ in range(n):
        yield ((rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-PI, PI)),
               (rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-PI, PI)),
               rng.uniform(0.3, 3.0))


# ----------------------------------------------------------------------------- conventions

def test_right_turn_increases_psi_and_goes_to_starboard():
    rho = 2.0
    p = DubinsPath((0.0, 0.0, 0.0), (rho, rho, PI / 2), rho)   # north -> east, quarter turn
    assert p.word == "RSR" and p.length_m == pytest.approx(PI * rho / 2, rel=1e-12)
    _, xs = _dense(p, 201)
    assert np.all(np.diff(xs[:, 2]) > 0)                      # psi increases
    assert np.all(xs[:, 3] == pytest.approx(1.0 / rho))        # kappa = +1/rho
    assert np.all(xs[1:, 1] > 0)                               # east of the start: starboard
    q = DubinsPath((0.0, 0.0, 0.0), (rho, -rho, -PI / 2), rho)  # north -> west: port
    assert q.word == "LSL" and q.length_m == pytest.approx(PI * rho / 2, rel=1e-12)
    _, xs = _dense(q, 201)
    assert np.all(np.diff(xs[:, 2]) < 0) and np.all(xs[:, 3] == pytest.approx(-1.0 / rho))


def test_motion_is_x_cos_psi_y_sin_psi():
    p = DubinsPath((1.0, -2.0, 0.3), (7.0, 4.0, -2.0), 1.5)
    h = 1e-6
    for s in np.linspace(0.01, p.length_m - 0.01, 50):
        a, b = p.sample(s - h), p.sample(s + h)
        x, y, psi, k = p.sample(s)
        assert (b[0] - a[0]) / (2 * h) == pytest.approx(math.cos(psi), abs=1e-6)
        assert (b[1] - a[1]) / (2 * h) == pytest.approx(math.sin(psi), abs=1e-6)


# -------------------------------------------------------------------------- closed forms

@pytest.mark.parametrize("psi", [0.0, 0.7, -2.5, PI])
def test_straight_line(psi):
    d = 7.3
    p = DubinsPath((1.0, 2.0, psi), (1.0 + d * math.cos(psi), 2.0 + d * math.sin(psi), psi), 1.0)
    assert p.word in ("LSL", "RSR")
    assert p.length_m == pytest.approx(d, rel=1e-12)
    assert p.segments[0][1] == pytest.approx(0, abs=1e-9)
    assert p.segments[2][1] == pytest.approx(0, abs=1e-9)


def test_u_turns():
    rho = 1.5
    p = DubinsPath((0.0, 0.0, 0.0), (0.0, 2 * rho, PI), rho)   # half circle to starboard
    assert p.length_m == pytest.approx(PI * rho, rel=1e-12) and _first_turn(p) == "R"
    p = DubinsPath((0.0, 0.0, 0.0), (-3.0, 2 * rho, PI), rho)  # half circle, then 3 m straight
    assert p.length_m == pytest.approx(PI * rho + 3.0, rel=1e-12)
    assert p.segments[0] == ("R", pytest.approx(PI * rho))
    assert p.segments[1] == ("S", pytest.approx(3.0))


def test_coincident_poses_give_an_empty_path():
    p = DubinsPath((3.0, 4.0, 1.0), (3.0, 4.0, 1.0 + 2 * PI), 1.0)
    assert p.length_m == pytest.approx(0.0, abs=1e-9)
    assert p.sample(0.0)[:3] == pytest.approx((3.0, 4.0, 1.0))


# Each word built from lengths where it is the optimum; the solver must find it again.
CASES = {
    "RSR": (PI / 2, 3.0, PI / 2),      # U-turn to starboard with a long straight
    "LSL": (PI / 2, 3.0, PI / 2),
    "RSL": (PI / 4, 3.0, PI / 4),      # lateral offset, same heading (S-bend)
    "LSR": (PI / 4, 3.0, PI / 4),
    "RLR": (0.5, 4.5, 0.5),            # close poses, middle arc longer than pi
    "LRL": (0.5, 4.5, 0.5),
}


@pytest.mark.parametrize("word", WORDS)
def test_each_word_is_found_where_it_is_shortest(word):
    rho = 1.3
    lengths = [rho * v for v in CASES[word]]
    start = (2.0, -1.0, 0.4)
    end = _build(word, lengths, rho, start)            # independent step-by-step build
    p = DubinsPath(start, end, rho)
    assert p.word == word
    assert p.length_m == pytest.approx(sum(lengths), rel=1e-9)
    assert [length for _, length in p.segments] == pytest.approx(lengths, rel=1e-9)
    words = all_words(start, end, rho)
    assert p.length_m == pytest.approx(min(v for v in words.values() if v is not None), rel=1e-12)
    assert words[word.translate(MIRROR)] is None or words[word.translate(MIRROR)] > p.length_m


def test_every_feasible_word_reaches_the_goal_and_shortest_is_chosen():
    checked = 0
    for start, end, rho in _random_pairs(300):
        words = all_words(start, end, rho)
        assert words["LSL"] is not None and words["RSR"] is not None   # CSC same side: always
        best = DubinsPath(start, end, rho)
        assert best.length_m == pytest.approx(min(v for v in words.values() if v is not None),
                                              rel=1e-12)
        assert best.length_m >= math.dist(start[:2], end[:2]) - 1e-12
        for w, length in words.items():
            if length is None:
                continue
            p = DubinsPath(start, end, rho, word=w)
            assert p.length_m == pytest.approx(length, rel=1e-12)
            dpos, dpsi = _pose_error(p.end_pose, end)
            assert dpos <= 1e-9 * (math.dist(start[:2], end[:2]) + rho)
            assert dpsi <= 1e-9
            assert p.sample(p.length_m)[:2] == pytest.approx(end[:2], abs=1e-9 * (10 + rho))
            checked += 1
        # mirror y -> -y, psi -> -psi swaps L and R and keeps every length
        m = all_words((start[0], -start[1], -start[2]), (end[0], -end[1], -end[2]), rho)
        for w, length in words.items():
            other = m[w.translate(MIRROR)]
            assert (length is None) == (other is None)
            if length is not None:
                assert other == pytest.approx(length, rel=1e-9, abs=1e-9)
    assert checked > 1000


def test_infeasible_word_is_refused():
    start, end = (0.0, 0.0, 0.0), (20.0, 0.0, 0.0)
    assert all_words(start, end, 1.0)["RLR"] is None
    with pytest.raises(ValueError, match="RLR"):
        DubinsPath(start, end, 1.0, word="RLR")
    with pytest.raises(ValueError):
        all_words(start, end, 0.0)


# ------------------------------------------------------------------------ sampled geometry

@pytest.mark.parametrize("start,end,rho", list(_random_pairs(6, seed=3)))
def test_sampled_path_is_continuous_and_measures_its_length(start, end, rho):
    p = DubinsPath(start, end, rho)
    s, xs = _dense(p)
    h = s[1] - s[0]
    steps = np.hypot(np.diff(xs[:, 0]), np.diff(xs[:, 1]))
    assert steps.max() <= h * (1 + 1e-9)                  # no position jump
    assert np.abs(np.diff(xs[:, 2])).max() <= h / rho * (1 + 1e-9)   # no heading jump
    assert steps.sum() == pytest.approx(p.length_m, rel=1e-6)        # chord sum = length
    # rebuild the end point from the sampled heading alone (trapezoid on x' = cos psi ...)
    c, sn = np.cos(xs[:, 2]), np.sin(xs[:, 2])
    x_end = start[0] + np.sum(0.5 * (c[1:] + c[:-1])) * h
    y_end = start[1] + np.sum(0.5 * (sn[1:] + sn[:-1])) * h
    assert (x_end, y_end) == pytest.approx(end[:2], abs=1e-6)
    assert xs[0, :3] == pytest.approx(start, abs=1e-12)
    dpos, dpsi = _pose_error(xs[-1, :3], end)
    assert dpos < 1e-9 * (p.length_m + rho) and dpsi < 1e-9
    # |curvature| is 1/rho on arcs, 0 on straights, and the heading rate matches it
    starts = np.cumsum([0.0] + [length for _, length in p.segments])
    for (kind, length), s0 in zip(p.segments, starts):
        if length < 1e-6:
            continue
        inside = (s > s0 + 1e-9) & (s < s0 + length - 1e-9)
        assert np.all(xs[inside, 3] == TURN_SIGN[kind] / rho)
    dpsi_ds = np.diff(xs[:, 2]) / h
    k_mid = xs[:-1, 3]
    ok = np.abs(dpsi_ds - k_mid) < 1e-6
    assert ok.mean() > 0.999                              # all but the samples at joints


def test_sample_is_clamped():
    p = DubinsPath((0.0, 0.0, 0.0), (5.0, 5.0, 1.0), 1.0)
    assert p.sample(-3.0) == p.sample(0.0)
    assert p.sample(p.length_m + 9.0) == p.sample(p.length_m)


# ------------------------------------------------------------------- 3-D path reference

RHO, SPEED, VZ, ACC = 1.5, 0.5, 0.2, 0.15
WAYPOINTS = [(0.0, 0.0, 0.0, None),
             (0.0, 0.0, 3.0, None),          # dive on the spot: a vertical leg
             (12.0, 0.0, 5.0, None),
             (12.0, 10.0, 11.0, None),       # steep: this leg is slowed for the vertical rate
             (2.0, 12.0, 11.0, PI),
             (-4.0, 3.0, 6.0, None)]


@pytest.fixture(scope="module")
def legs():
    return DubinsLegs(WAYPOINTS, RHO, SPEED, VZ, ACC)


@pytest.fixture(scope="module")
def run(legs):
    dt = 2e-3
    t = np.arange(0.0, legs.duration_s + dt, dt)
    refs = [legs(v) for v in t]
    return (dt, t, np.array([r.eta_d for r in refs]), np.array([r.deta_d for r in refs]),
            np.array([r.ddeta_d for r in refs]))


def test_legs_start_and_end_at_rest_on_the_waypoints(legs):
    r0, r1 = legs(0.0), legs(legs.duration_s)
    assert r0.eta_d[:3] == pytest.approx(WAYPOINTS[0][:3], abs=1e-12)
    assert r1.eta_d[:3] == pytest.approx(WAYPOINTS[-1][:3], abs=1e-9)
    assert r0.deta_d == pytest.approx((0, 0, 0, 0), abs=1e-15)
    assert r1.deta_d == pytest.approx((0, 0, 0, 0), abs=1e-15)
    assert legs(legs.duration_s + 10.0) == r1 and legs(-1.0) == r0
    # heading at the end: the incoming leg's direction (from (2, 12) to (-4, 3)), unwrapped
    incoming = math.atan2(3 - 12, -4 - 2)
    assert math.remainder(r1.eta_d[3] - incoming, 2 * PI) == pytest.approx(0, abs=1e-9)
    assert legs.headings[4] == PI
    assert [p.word if p else None for p in legs.paths][0] is None      # the dive
    assert len(legs.leg_end_times_s) == len(WAYPOINTS) - 1
    assert legs.leg_end_times_s[-1] == legs.duration_s


def test_legs_pass_the_waypoints_in_order(legs):
    for k, t_end in enumerate(legs.leg_end_times_s):
        x, y, z, psi = legs(t_end).eta_d
        wx, wy, wz, _ = WAYPOINTS[k + 1]
        assert (x, y) == pytest.approx((wx, wy), abs=1e-9)
        assert z == pytest.approx(wz, abs=0.05)      # depth blends cut the corner by dm b / 4
        assert math.remainder(psi - legs.headings[k + 1], 2 * PI) == pytest.approx(0, abs=1e-9)
        assert legs.leg_index(t_end - 1e-6) == k
        assert legs.leg_index(t_end + 1e-6) == min(k + 1, len(WAYPOINTS) - 2)
    # the dive holds x, y, psi and moves at most at the vertical rate
    t_dive = legs.leg_end_times_s[0]
    assert t_dive == pytest.approx(3.0 / VZ + VZ / ACC, rel=1e-9)       # trapezoid
    r = legs(0.5 * t_dive)
    assert r.eta_d[:2] == (0.0, 0.0) and r.deta_d == pytest.approx((0, 0, VZ, 0))


def test_reference_is_continuous_with_bounded_acceleration(legs, run):
    dt, t, eta, deta, dd = run
    vmax = np.hypot(deta[:, 0], deta[:, 1]).max()
    assert vmax == pytest.approx(SPEED, rel=1e-9)             # reaches the commanded speed
    assert np.abs(np.diff(eta[:, :3], axis=0)).max() <= SPEED * dt * 1.0001
    assert np.abs(np.diff(eta[:, 3])).max() <= SPEED / RHO * dt * 1.0001   # yaw: no jumps
    # velocity continuous: steps bounded by the acceleration bound times dt
    bound = ACC + SPEED ** 2 / RHO
    assert np.linalg.norm(np.diff(deta[:, :3], axis=0), axis=1).max() <= bound * dt * 1.0001
    assert np.linalg.norm(dd[:, :3], axis=1).max() <= bound + 1e-9
    assert np.abs(deta[:, 2]).max() <= VZ * (1 + 1e-12)
    assert np.abs(deta[:, 2]).max() == pytest.approx(VZ, rel=1e-6)
    # heading follows the path tangent wherever the vehicle moves horizontally
    vh = np.hypot(deta[:, 0], deta[:, 1])
    moving = vh > 1e-3
    assert np.allclose(np.arctan2(deta[moving, 1], deta[moving, 0]),
                       np.arctan2(np.sin(eta[moving, 3]), np.cos(eta[moving, 3])), atol=1e-9)
    # yaw rate = curvature * speed, signed: |r| is v / rho on arcs, 0 on straights
    r_over_v = np.abs(deta[moving, 3]) / vh[moving]
    on_arc = np.isclose(r_over_v, 1.0 / RHO, rtol=1e-9)
    assert np.all(on_arc | np.isclose(r_over_v, 0.0, atol=1e-12))
    assert on_arc.any() and (~on_arc).any()


def test_derivatives_match_finite_differences_away_from_joints(legs, run):
    dt, t, eta, deta, dd = run
    fd_v = (eta[2:] - eta[:-2]) / (2 * dt)
    fd_a = (deta[2:] - deta[:-2]) / (2 * dt)
    # leave out the samples whose central difference straddles a joint
    joints = np.array(legs.joint_times_s)
    idx = np.searchsorted(joints, t[1:-1])
    near = np.minimum(np.abs(t[1:-1] - joints[np.clip(idx - 1, 0, len(joints) - 1)]),
                      np.abs(t[1:-1] - joints[np.clip(idx, 0, len(joints) - 1)]))
    smooth = near > 1.5 * dt
    assert smooth.mean() > 0.99
    err_v = np.abs(fd_v - deta[1:-1])
    assert err_v[smooth].max() < 1e-6
    # across a joint x, y, z stay C1: the error is only that of an acceleration jump
    assert err_v[:, :3].max() < 0.5 * (ACC + SPEED ** 2 / RHO) * dt
    assert np.abs(fd_a[smooth] - dd[1:-1][smooth]).max() < 1e-6


def test_slowing_on_a_steep_leg(legs):
    k = 2                                   # (12, 0, 5) -> (12, 10, 9)
    path = legs.paths[k]
    slope = 6.0 / path.length_m
    assert slope * SPEED > VZ               # too steep at full speed
    t_mid = 0.5 * (legs.leg_end_times_s[k - 1] + legs.leg_end_times_s[k])
    r = legs(t_mid)
    assert math.hypot(r.deta_d[0], r.deta_d[1]) == pytest.approx(VZ / slope, rel=1e-9)
    assert r.deta_d[2] == pytest.approx(VZ, rel=1e-9)


def test_default_headings():
    d = DubinsLegs([(0, 0, 0, None), (10, 0, 0, None), (10, 10, 0, None)], 1.0, 0.5, 0.3, 0.2)
    assert d.headings == pytest.approx([0.0, PI / 4, PI / 2])     # toward, bisector, incoming
    assert d.leg_index(0.0) == 0 and d.leg_index(d.duration_s) == 1
    # a single straight leg: trapezoid, duration = L / v + v / a
    s = DubinsLegs([(0, 0, 2, None), (0, 8, 2, None)], 1.0, 0.5, 0.3, 0.25)
    assert s.duration_s == pytest.approx(8 / 0.5 + 0.5 / 0.25, rel=1e-12)
    assert s(1.0).deta_d == pytest.approx((0.0, 0.25, 0.0, 0.0), abs=1e-15)
    assert s(1.0).ddeta_d == pytest.approx((0.0, 0.25, 0.0, 0.0), abs=1e-15)
    # too short to reach the speed: triangle
    tri = DubinsLegs([(0, 0, 0, None), (1, 0, 0, None)], 1.0, 2.0, 0.3, 0.5)
    assert tri.duration_s == pytest.approx(2 * math.sqrt(1.0 / 0.5), rel=1e-12)
    with pytest.raises(ValueError):
        DubinsLegs([(0, 0, 0, None)], 1.0, 0.5, 0.3, 0.2)
    with pytest.raises(ValueError, match="speed_mps"):
        DubinsLegs([(0, 0, 0, None), (1, 0, 0, None)], 1.0, 0.0, 0.3, 0.2)


def test_call_is_cheap(legs):
    ts = np.linspace(0.0, legs.duration_s, 20000).tolist()
    t0 = time.perf_counter()
    for t in ts:
        legs(t)
    per_call = (time.perf_counter() - t0) / len(ts)
    assert per_call < 25e-6                 # about 1-2 us on the development machine
