"""Dubins paths in the horizontal NED plane and a time-parameterised 3-D mission reference.

Conventions (DESIGN section 2)
------------------------------
x north, y east, heading psi from north, clockwise positive: forward motion at unit speed is
x' = cos(psi), y' = sin(psi). Seen from above (north up, east right) psi increasing is a turn
to starboard, so in this module

* ``R`` (right) arc: psi increases, signed curvature kappa = dpsi/ds = +1/rho, the centre of
  the turn lies to starboard (bearing psi + pi/2);
* ``L`` (left) arc: psi decreases, kappa = -1/rho;
* ``S`` straight: kappa = 0.

Algebraically (x, y, psi) are the textbook (x, y, theta) with theta counter-clockwise from x,
so the textbook formulas (Shkel & Lumelsky 2001; LaValle, *Planning Algorithms* 15.3.1;
A. Walker's ``dubins.c``) apply unchanged once their "L" (theta increasing) is read as our
``R`` and their "R" as our ``L``: our RSR is their LSL, our LRL their RLR, and so on.

Headings are unwrapped: psi(s) = psi0 + integral of kappa ds, continuous along a path (and
along all legs of a ``DubinsLegs``); the end heading equals the requested one modulo 2 pi.

``DubinsLegs`` (the mission reference)
--------------------------------------
The path parameter s is the horizontal arc length along successive Dubins paths, and depth
is a function of s: linear along each leg, with |dz/ds| = |z1 - z0| / L_leg. Speed v = ds/dt
is the horizontal speed along the path. Choices, each documented where it is made:

* vertical rate: on a leg whose depth change needs |dz/ds| * speed > max_vertical_rate, the
  horizontal speed on that leg is lowered to max_vertical_rate / |dz/ds| (the path and the
  depth profile stay as planned, the leg just takes longer);
* a leg with no horizontal motion (same x, y, heading; different depth) is a vertical leg:
  s is then the depth travelled, v the vertical speed (<= max_vertical_rate), and the speed
  is brought to zero at both of its ends;
* where the depth slope changes at an interior waypoint, z(s) is blended with a parabola over
  [s_w - b, s_w + b] so that the vertical velocity stays continuous; b is chosen so that the
  vertical acceleration v^2 |d2z/ds2| stays <= max_accel, the speed is held constant across
  the blend, and the depth at the waypoint itself is off by |delta slope| * b / 4;
* speed: the time-optimal profile under the per-leg speed limits with |dv/dt| bounded, from
  rest to rest (trapezoidal on a single leg): the 3-D tangential acceleration
  |dv/dt| * sqrt(1 + (dz/ds)^2) is <= max_accel, so with the blends at constant speed
  |d2p/dt2| <= max_accel + speed^2 / rho everywhere.

Position and NED velocity are continuous; the yaw rate kappa * v jumps where a Dubins arc
meets a straight (curvature is discontinuous on any Dubins path), and ddeta_d carries only
the smooth part kappa * dv/dt of the yaw acceleration.
"""
from __future__ import annotations

import math
from bisect import bisect_right

from autopilot.messages import Reference

_TWO_PI = 2.0 * math.pi
_sin = math.sin
_cos = math.cos
_sqrt = math.sqrt

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
TURN_SIGN = {"R": 1.0, "L": -1.0, "S": 0.0}   # sign of dpsi/ds on each kind of segment
_SNAP = 1e-10           # a normalised arc within this of 2 pi is a spurious full loop: 0
_EPS = 1e-10            # tangency tolerance: a word that just touches feasibility is feasible


def _mod2pi(a: float) -> float:
    return a % _TWO_PI


def _snap(a: float) -> float:
    a = a % _TWO_PI
    return 0.0 if _TWO_PI - a < _SNAP else a


def _wrap(a: float) -> float:
    """a mapped to [-pi, pi)."""
    return (a + math.pi) % _TWO_PI - math.pi


# ---- the six words in normalised form (rho = 1, start at the origin heading alpha relative
# to the start->end bearing, end at (d, 0) with relative heading beta). Each returns the three
# normalised segment lengths (t, p, q) or None. Comments give the textbook word each is.

def _same_side(x: float, y: float, t_raw: float, q_raw: float, turn: float):
    """t, p, q of a same-direction word from the tangent vector (x, y); ``t_raw``/``q_raw``
    are the arcs before wrapping and ``turn`` the whole heading change (one arc's worth).
    hypot (accurate near 0, unlike sqrt of the textbook p^2); when the circles (nearly)
    coincide the split between the arcs is arbitrary and may wrap into a spurious loop, so
    put the whole turn in one arc (endpoint error <= 1e-12 rho)."""
    p = math.hypot(x, y)
    p = p if p > 1e-12 else 0.0
    t, q = _mod2pi(t_raw), _mod2pi(q_raw)
    if (_TWO_PI - t) * p < 1e-12:
        t, q = 0.0, _mod2pi(turn)
    elif (_TWO_PI - q) * p < 1e-12:
        t, q = _mod2pi(turn), 0.0
    return t, p, q


def _rsr(d, a, b, sa, sb, ca, cb, cab):           # textbook LSL
    x, y = d + sa - sb, cb - ca
    tmp = math.atan2(y, x)
    return _same_side(x, y, tmp - a, b - tmp, b - a)


def _lsl(d, a, b, sa, sb, ca, cb, cab):           # textbook RSR
    x, y = d - sa + sb, ca - cb
    tmp = math.atan2(y, x)
    return _same_side(x, y, a - tmp, tmp - b, a - b)


def _rsl(d, a, b, sa, sb, ca, cb, cab):           # textbook LSR
    p_sq = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
    if p_sq < -_EPS:
        return None
    p_sq = max(p_sq, 0.0)
    p = _sqrt(p_sq)
    tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
    return _mod2pi(tmp - a), p, _mod2pi(tmp - b)


def _lsr(d, a, b, sa, sb, ca, cb, cab):           # textbook RSL
    p_sq = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb)
    if p_sq < -_EPS:
        return None
    p_sq = max(p_sq, 0.0)
    p = _sqrt(p_sq)
    tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
    return _mod2pi(a - tmp), p, _mod2pi(b - tmp)


def _lrl(d, a, b, sa, sb, ca, cb, cab):           # textbook RLR
    # CCC words: n is the distance between the outer turn centres (in rho), the middle arc
    # 2 pi - 2 asin(n / 4) (the textbook acos((8 - n^2) / 8), well conditioned near n = 0)
    x, y = d - sa + sb, ca - cb
    n = math.hypot(x, y)
    if n > 4.0 + _EPS:
        return None
    p = _TWO_PI - 2.0 * math.asin(min(0.25 * n, 1.0))
    t = _mod2pi(a - math.atan2(y, x) + p / 2.0)
    return t, p, _mod2pi(a - b - t + p)


def _rlr(d, a, b, sa, sb, ca, cb, cab):           # textbook LRL
    x, y = d + sa - sb, ca - cb
    n = math.hypot(x, y)
    if n > 4.0 + _EPS:
        return None
    p = _TWO_PI - 2.0 * math.asin(min(0.25 * n, 1.0))
    t = _mod2pi(-a - math.atan2(y, x) + p / 2.0)
    return t, p, _mod2pi(b - a - t + p)


_SOLVERS = {"LSL": _lsl, "RSR": _rsr, "LSR": _lsr, "RSL": _rsl, "RLR": _rlr, "LRL": _lrl}


def _normalised(start, end, rho):
    x0, y0, psi0 = start
    x1, y1, psi1 = end
    dx, dy = x1 - x0, y1 - y0
    dist = math.hypot(dx, dy)
    # coincident points: any bearing is valid; the start heading avoids a spurious loop
    theta = math.atan2(dy, dx) if dist > 1e-12 * rho else psi0
    a, b = _mod2pi(psi0 - theta), _mod2pi(psi1 - theta)
    return dist / rho, a, b


def _solve_all(start, end, rho) -> dict:
    if not rho > 0.0:
        raise ValueError(f"turn radius must be > 0, got {rho}")
    d, a, b = _normalised(start, end, rho)
    args = (d, a, b, _sin(a), _sin(b), _cos(a), _cos(b), _cos(a - b))
    out = {}
    for word in WORDS:
        r = _SOLVERS[word](*args)
        if r is not None:   # snap arcs, never the straight (a 2 pi rho straight is real)
            r = (_snap(r[0]), r[1] if word[1] == "S" else _snap(r[1]), _snap(r[2]))
        out[word] = r
    return out


def all_words(start, end, rho: float) -> dict:
    """Length (m) of each of the six words from pose ``start`` = (x, y, psi) to ``end`` with
    turn radius ``rho``, or None where the word has no solution."""
    return {w: (None if r is None else rho * (r[0] + r[1] + r[2]))
            for w, r in _solve_all(start, end, rho).items()}


class DubinsPath:
    """The shortest Dubins path (or the one of ``word``) between two NED poses.

    ``segments`` is [(kind, length_m)] with kind in "L", "S", "R" (three entries, some may be
    zero); ``sample(s)`` -> (x, y, psi, curvature) at arc length s, clamped to [0, length_m];
    curvature is signed (+1/rho on R arcs, -1/rho on L, 0 on straights; at a joint, that of
    the segment that starts there). ``end_pose`` is where the path actually ends (equal to
    ``end`` within rounding, psi unwrapped from ``start``).
    """

    def __init__(self, start, end, rho: float, word: str | None = None):
        self.start = tuple(float(v) for v in start)
        self.end = tuple(float(v) for v in end)
        self.rho = float(rho)
        sols = _solve_all(self.start, self.end, self.rho)
        if word is None:
            # shortest; among ties (the same path spelt twice, e.g. R = RSR with S = R = 0 =
            # LSR with L = S = 0) the word with the fewest non-empty segments, then WORDS order
            ok = [w for w in WORDS if sols[w] is not None]
            shortest = min(sum(sols[w]) for w in ok)
            ties = [w for w in ok if sum(sols[w]) <= shortest + 1e-12 * (1.0 + shortest)]
            word = min(ties, key=lambda w: sum(1 for v in sols[w] if v > 1e-12))
        elif sols.get(word) is None:
            raise ValueError(f"word {word!r} has no solution between {start} and {end}")
        self.word = word
        rho = self.rho
        self.segments = [(k, rho * n) for k, n in zip(word, sols[word])]
        self.length_m = rho * sum(sols[word])
        # internal table of the segments with positive length: start s, start pose, kappa
        self._s0, self._seg = [], []
        x, y, psi = self.start
        s = 0.0
        for kind, length in self.segments:
            if length <= 1e-12 * rho:      # rounding dust: keeps the joints clean
                continue
            kappa = TURN_SIGN[kind] / rho
            self._s0.append(s)
            self._seg.append((x, y, psi, _sin(psi), _cos(psi), kappa))
            x, y, psi = self._advance(x, y, psi, kappa, length)
            s += length
        if not self._seg:
            self._s0.append(0.0)
            self._seg.append((x, y, psi, _sin(psi), _cos(psi), 0.0))
        self.end_pose = (x, y, psi)

    @staticmethod
    def _advance(x, y, psi, kappa, ds):
        if kappa == 0.0:
            return x + _cos(psi) * ds, y + _sin(psi) * ds, psi
        p1 = psi + kappa * ds
        return x + (_sin(p1) - _sin(psi)) / kappa, y - (_cos(p1) - _cos(psi)) / kappa, p1

    def segment_starts_m(self) -> list[float]:
        """Arc length at which each positive-length segment starts."""
        return list(self._s0)

    def sample(self, s: float) -> tuple[float, float, float, float]:
        s = min(max(s, 0.0), self.length_m)
        i = bisect_right(self._s0, s) - 1
        x0, y0, p0, s0, c0, k = self._seg[i]
        ds = s - self._s0[i]
        if k == 0.0:
            return x0 + c0 * ds, y0 + s0 * ds, p0, 0.0
        p = p0 + k * ds
        return x0 + (_sin(p) - s0) / k, y0 - (_cos(p) - c0) / k, p, k

    def __repr__(self) -> str:
        segs = ", ".join(f"{k}{length:.3f}" for k, length in self.segments)
        return f"DubinsPath({self.word}: {segs}; {self.length_m:.3f} m)"


# ------------------------------------------------------------------------ the 3-D reference

class DubinsLegs:
    """A 3-D path-following reference through ``waypoints`` [(x, y, z, psi or None)] (NED).

    Headings: a given psi is used as is; None at an interior waypoint is the bisector of the
    incoming and outgoing leg directions, at the first waypoint the direction to the next,
    at the last the direction of the incoming leg. Successive Dubins paths of radius
    ``turn_radius_m`` join the poses; see the module docstring for depth, vertical rate and
    the speed profile. ``self(t)`` -> Reference with eta_d = (x, y, z, psi tangent), t in
    seconds from the start of the first leg (clamped to [0, duration_s]).
    """

    def __init__(self, waypoints, turn_radius_m: float, speed_mps: float,
                 max_vertical_rate_mps: float, max_accel_mps2: float):
        for name, v in (("turn_radius_m", turn_radius_m), ("speed_mps", speed_mps),
                        ("max_vertical_rate_mps", max_vertical_rate_mps),
                        ("max_accel_mps2", max_accel_mps2)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        wps = [(float(w[0]), float(w[1]), float(w[2]), None if w[3] is None else float(w[3]))
               for w in waypoints]
        if len(wps) < 2:
            raise ValueError("DubinsLegs needs at least two waypoints")
        rho, vmax, vz, amax = (float(turn_radius_m), float(speed_mps),
                               float(max_vertical_rate_mps), float(max_accel_mps2))
        self.turn_radius_m, self.speed_mps = rho, vmax
        self.max_vertical_rate_mps, self.max_accel_mps2 = vz, amax
        self.waypoints = wps
        self.headings = self._headings(wps)
        eps = 1e-9 * max(1.0, rho)

        # ---- legs: kind "h" (Dubins path), "v" (vertical), "0" (nothing to do)
        legs = []
        psi = self.headings[0]
        for k in range(len(wps) - 1):
            (x0, y0, z0, _), (x1, y1, z1, _) = wps[k], wps[k + 1]
            path = DubinsPath((x0, y0, psi), (x1, y1, self.headings[k + 1]), rho)
            if path.length_m > eps:
                legs.append(dict(kind="h", path=path, length=path.length_m, z0=z0, z1=z1,
                                 slope=(z1 - z0) / path.length_m, psi=psi))
                psi = path.end_pose[2]
            elif abs(z1 - z0) > eps:
                legs.append(dict(kind="v", x=x1, y=y1, length=abs(z1 - z0), z0=z0, z1=z1,
                                 slope=math.copysign(1.0, z1 - z0), psi=psi))
            else:
                legs.append(dict(kind="0", length=0.0, psi=psi, z0=z0, z1=z1))
        self.paths = [leg.get("path") for leg in legs]
        s = 0.0
        for leg in legs:
            leg["s0"] = s
            s += leg["length"]
            leg["s1"] = s
            if leg["kind"] == "h":
                # vertical-rate choice: slow the horizontal speed on a steep leg
                m = abs(leg["slope"])
                leg["vlim"] = min(vmax, vz / m) if m > 0.0 else vmax
                leg["acc"] = amax / _sqrt(1.0 + m * m)     # 3-D tangential accel <= amax
            elif leg["kind"] == "v":
                leg["vlim"], leg["acc"] = vz, amax
            leg["b0"] = leg["b1"] = 0.0
        self.length_m = s
        active = [leg for leg in legs if leg["kind"] != "0"]

        # ---- junctions between consecutive active legs: blends or full stops
        junctions = []     # (s, half-width b, speed cap inside the blend, dslope, z at joint)
        stops = set()      # indices into `active` of legs preceded by a full stop
        for j in range(1, len(active)):
            la, lb = active[j - 1], active[j]
            if la["kind"] == "h" and lb["kind"] == "h":
                dm = lb["slope"] - la["slope"]
                if abs(dm) <= 1e-12:
                    continue
                cap = min(la["vlim"], lb["vlim"])
                b = min(cap * cap * abs(dm) / (2.0 * amax), 0.5 * la["length"],
                        0.5 * lb["length"])
                cap = min(cap, _sqrt(2.0 * amax * b / abs(dm)))
                la["b1"] = lb["b0"] = b
                la["dm1"] = lb["dm0"] = dm
                junctions.append((lb["s0"], b, cap, dm, lb["z0"]))
            elif not (la["kind"] == lb["kind"] == "v" and la["slope"] == lb["slope"]):
                stops.add(j)

        # ---- speed regions: (s0, length, limit, accel or None for constant speed)
        regions, caps = [], [0.0]
        jmap = {junc[0]: junc for junc in junctions}
        for j, leg in enumerate(active):
            if j in stops:
                caps[-1] = 0.0
            a0, a1 = leg["s0"] + leg["b0"], leg["s1"] - leg["b1"]
            regions.append((a0, max(0.0, a1 - a0), leg["vlim"], leg["acc"]))
            caps.append(math.inf)
            if leg["b1"] > 0.0:
                sj, b, cap, _, _ = jmap[leg["s1"]]
                regions.append((sj - b, 2.0 * b, cap, None))
                caps.append(math.inf)
        caps[-1] = 0.0
        n = len(regions)
        u = [min(caps[i], regions[i - 1][2] if i > 0 else math.inf,
                 regions[i][2] if i < n else math.inf) for i in range(n + 1)]
        for i in range(n):                                   # forward pass
            _, ln, _, acc = regions[i]
            reach = u[i] if acc is None else _sqrt(u[i] * u[i] + 2.0 * acc * ln)
            u[i + 1] = min(u[i + 1], reach)
        for i in range(n - 1, -1, -1):                       # backward pass
            _, ln, _, acc = regions[i]
            reach = u[i + 1] if acc is None else _sqrt(u[i + 1] ** 2 + 2.0 * acc * ln)
            u[i] = min(u[i], reach)

        # ---- time pieces (t0, s0, v0, a): s = s0 + v0 tau + a tau^2 / 2
        pieces = []
        t = 0.0
        for i, (s0, ln, lim, acc) in enumerate(regions):
            if ln <= 0.0:
                continue
            u0, u1 = u[i], u[i + 1]
            if acc is None and u0 > 0.0:
                pieces.append((t, s0, u0, 0.0))
                t += ln / u0
                continue
            acc = acc if acc is not None else amax
            vp2 = min(lim * lim, 0.5 * (u0 * u0 + u1 * u1 + 2.0 * acc * ln))
            vp = _sqrt(vp2)
            s_acc = max(0.0, (vp2 - u0 * u0) / (2.0 * acc))
            s_dec = max(0.0, (vp2 - u1 * u1) / (2.0 * acc))
            s_cru = ln - s_acc - s_dec
            if s_acc > 0.0:
                pieces.append((t, s0, u0, acc))
                t += (vp - u0) / acc
            if s_cru > 1e-12 * max(1.0, ln):
                pieces.append((t, s0 + s_acc, vp, 0.0))
                t += s_cru / vp
            if s_dec > 0.0:
                pieces.append((t, s0 + ln - s_dec, vp, -acc))
                t += (vp - u1) / acc
        pieces.append((t, self.length_m, 0.0, 0.0))          # at rest at the end
        self.duration_s = t
        self._tp = pieces
        self._t0 = [p[0] for p in pieces]
        self._s_tp = [p[1] for p in pieces]     # arc length at each piece's start (_time_at)

        # ---- geometry + depth pieces over s, one table, one bisect per call
        gp = []
        for leg in active:
            if leg["kind"] == "v":
                gp.append((leg["s0"], leg["x"], leg["y"], leg["psi"], 0.0, 0.0, 0.0, 0.0,
                           leg["z0"], leg["slope"], 0.0))
                continue
            path, s0, ln = leg["path"], leg["s0"], leg["length"]
            cuts = {0.0, leg["b0"], ln - leg["b1"], *path.segment_starts_m()}
            cuts = sorted(c for c in cuts if 0.0 <= c < ln)
            for c, c_next in zip(cuts, cuts[1:] + [ln]):
                if c_next - c <= 0.0:
                    continue
                i = bisect_right(path._s0, 0.5 * (c + c_next)) - 1
                x0, y0, p0, sp0, cp0, k = path._seg[i]
                x, y, p = DubinsPath._advance(x0, y0, p0, k, c - path._s0[i])
                z, dz, ddz = self._depth(leg, c, 0.5 * (c + c_next))
                gp.append((s0 + c, x, y, p, _sin(p), _cos(p), k, 1.0, z, dz, ddz))
        if not gp:                      # nothing to fly: hold the first waypoint
            x, y, z, _ = wps[0]
            p = self.headings[0]
            gp.append((0.0, x, y, p, 0.0, 0.0, 0.0, 0.0, z, 0.0, 0.0))
        self._gp = gp
        self._gs = [g[0] for g in gp]

        # ---- leg bookkeeping (for mission progress)
        self.leg_end_times_s = [self._time_at(leg["s1"]) for leg in legs]
        self.leg_end_times_s[-1] = self.duration_s
        # times where the acceleration (or the curvature, hence the yaw rate) may jump
        self.joint_times_s = sorted({p[0] for p in pieces} | {self._time_at(g[0]) for g in gp})

    # ------------------------------------------------------------------ construction helpers
    @staticmethod
    def _headings(wps):
        n = len(wps)
        dirs = []
        for k in range(n - 1):
            dx, dy = wps[k + 1][0] - wps[k][0], wps[k + 1][1] - wps[k][1]
            dirs.append(math.atan2(dy, dx) if math.hypot(dx, dy) > 1e-9 else None)
        # legs without horizontal displacement take the nearest defined direction
        raw = list(dirs)
        known = [d for d in dirs if d is not None]
        fallback = known[0] if known else next((w[3] for w in wps if w[3] is not None), 0.0)
        last = None
        for k, d in enumerate(dirs):
            if d is None:
                nxt = next((e for e in dirs[k:] if e is not None), None)
                dirs[k] = last if last is not None else (nxt if nxt is not None else fallback)
            last = dirs[k]
        out = []
        for k, w in enumerate(wps):
            if w[3] is not None:
                out.append(w[3])
            elif k > 0 and raw[k - 1] is None:
                out.append(out[-1])         # straight below/above: keep the heading (dive)
            elif k == 0:
                out.append(dirs[0])
            elif k == n - 1:
                out.append(dirs[-1])
            else:
                out.append(dirs[k - 1] + 0.5 * _wrap(dirs[k] - dirs[k - 1]))
        return out

    @staticmethod
    def _depth(leg, c, probe):
        """z, dz/ds, d2z/ds2 at local arc length c of a horizontal leg, on the piece that
        contains local arc length ``probe``."""
        ln, m, z0, z1 = leg["length"], leg["slope"], leg["z0"], leg["z1"]
        b0, b1 = leg["b0"], leg["b1"]
        if probe < b0:                          # second half of the blend at the start
            dm = leg["dm0"]
            m_in = m - dm
            w = c + b0
            return (z0 + m_in * c + dm / (4.0 * b0) * w * w, m_in + dm / (2.0 * b0) * w,
                    dm / (2.0 * b0))
        if probe > ln - b1:                     # first half of the blend at the end
            dm = leg["dm1"]
            sig = c - ln                        # <= 0: arc length from the end waypoint
            w = sig + b1
            return (z1 + m * sig + dm / (4.0 * b1) * w * w, m + dm / (2.0 * b1) * w,
                    dm / (2.0 * b1))
        return z0 + m * c, m, 0.0

    def _time_at(self, s: float) -> float:
        tp = self._tp
        i = bisect_right(self._s_tp, s) - 1
        i = max(0, min(i, len(tp) - 1))
        t0, s0, v0, a = tp[i]
        if i == len(tp) - 1:
            return t0
        ds = s - s0
        if a == 0.0:
            return t0 + ds / v0
        v = _sqrt(max(0.0, v0 * v0 + 2.0 * a * ds))
        return t0 + (v - v0) / a

    # ------------------------------------------------------------------------------ queries
    def leg_index(self, t: float) -> int:
        """Index i of the active leg (from waypoint i to i + 1); the last leg once finished."""
        return min(bisect_right(self.leg_end_times_s, t), len(self.leg_end_times_s) - 1)

    def progress(self, t: float) -> tuple[float, float, float]:
        """(s, ds/dt, d2s/dt2) at time t: arc length along the path and its derivatives."""
        if t <= 0.0:
            t = 0.0
        i = bisect_right(self._t0, t) - 1
        t0, s0, v0, a = self._tp[i]
        tau = t - t0
        v = v0 + a * tau
        return min(s0 + (v0 + 0.5 * a * tau) * tau, self.length_m), v, a

    def __call__(self, t: float) -> Reference:
        s, v, a = self.progress(t)
        gs = self._gs
        j = bisect_right(gs, s) - 1
        if j < 0:
            j = 0
        g0, x0, y0, p0, sp0, cp0, k, h, z0, dz0, ddz = self._gp[j]
        ds = s - g0
        if k == 0.0:
            p, sp, cp = p0, sp0, cp0
            x, y = x0 + h * cp * ds, y0 + h * sp * ds
        else:
            p = p0 + k * ds
            sp, cp = _sin(p), _cos(p)
            x, y = x0 + (sp - sp0) / k, y0 - (cp - cp0) / k
        dz = dz0 + ddz * ds
        v2k = v * v * k
        return Reference(
            (x, y, z0 + (dz0 + 0.5 * ddz * ds) * ds, p),
            (h * cp * v, h * sp * v, dz * v, k * v),
            (h * (cp * a - sp * v2k), h * (sp * a + cp * v2k), dz * a + ddz * v * v, k * a))
