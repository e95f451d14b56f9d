"""Dubins paths in the horizontal NED plane: the six words, the shortest path, sampling.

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
along all legs of a ``DubinsLegs``, guidance/dubins_legs.py); the end heading equals the
requested one modulo 2 pi.
"""
from __future__ import annotations

import math
from bisect import bisect_right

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

    def pose_on_segment(self, s: float, probe: float) -> tuple[float, float, float, float]:
        """(x, y, psi, curvature) at arc length s, on the segment that contains arc length
        ``probe`` (a joint belongs to the segment of the probe's side), unclamped."""
        i = bisect_right(self._s0, probe) - 1
        x0, y0, p0, _, _, k = self._seg[i]
        x, y, p = self._advance(x0, y0, p0, k, s - self._s0[i])
        return x, y, p, k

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
