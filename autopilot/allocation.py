"""Thrust allocation (DESIGN 4.5): tau = [X, Y, Z, N] -> per-thruster thrust -> normalised command.

``tau = B f`` with ``B = frame.B`` (4 x n); every thrust ``f_i`` stays within
``[-max_reverse_n, max_forward_n]`` of its thruster's curve, and ``ThrusterCurve.command`` turns it
into the normalised command in [-1, 1]. Pure and clock-free: ``Allocator.allocate`` maps a demand
to an ``Allocation`` and keeps no state between calls (only the healthy mask, changed by
``set_healthy``).

Two methods:

``"pinv"`` (the default)
    ``f = B+ tau`` with the pseudo-inverse of the healthy columns precomputed as plain tuples: a
    call is a few dozen float operations in pure Python, no numpy per step. If that minimum-norm
    thrust fits the box (the usual case) it is the answer. Otherwise, desaturation:

    1. **Null space.** The thrusters split into groups sharing no axis (vectored6: the four
       horizontal and the two vertical thrusters); where a group's null space is one-dimensional,
       ``f + t v`` gives the same tau for every t, and the allowed t for each thruster lies
       between two lines in the scale s. The largest s for which the intervals still meet comes
       from the pairs of lines (6 pairs for 4 thrusters), then the t closest to 0 is taken (least
       |f|, since v is orthogonal to B+ tau). On vectored6 this is exact: the same reachable set
       and the same least-|f| thrust as "lsq". Without it the min-norm solution scaled 12.6 % of
       the reachable random demands of the benchmark (the 51 N forward / 40 N reverse limits are
       asymmetric, so shifting load between the front and rear pairs matters). Groups with two or
       more redundant directions get no such shift (min-norm only); none of the shipped frames
       has one.
    2. **Scaling, never per-thruster clipping** (clipping turns the force in an arbitrary
       direction), in one of two ways:

       - ``desaturation="priority"`` (default): heave first, then yaw, then surge and sway
         together. Each level gets the largest scale in [0, 1] that fits in the thrust the levels
         before it left over. Depth (the vehicle is 13 N buoyant) and heading are kept whole
         whenever they are achievable at all; the horizontal translation is shortened but keeps
         its direction X : Y (the course).
       - ``desaturation="uniform"``: one scale for the whole of tau, the largest in (0, 1] that
         fits (forward and reverse limits differ; both are honoured). The achieved force is
         exactly parallel to the demand, but when surge or sway exceed the horizontal
         thrusters' reach, heave and yaw shrink with them.

``"lsq"``
    ``scipy.optimize.lsq_linear`` (BVLS, exact active set) minimising ``|B f - tau|`` over the
    box. Ties toward small |f| by a second pass: the achieved ``tau1 = B f`` is unique, the f may
    not be, so BVLS again on ``[B; 1e-6 I] f = [tau1; 0]`` (the target is reachable, so the weak
    regularisation block stays well conditioned; bias on tau ~1e-12 relative). Skipped when the
    unconstrained min-norm solution already fits. When saturated it gives the least error in raw
    units, which add N and N m, so yaw is traded for surge and the direction of tau is not kept.

Why "pinv" with priority desaturation is the default (``python -m benchmarks.allocation``,
vectored6, 2000 seeded demands, 44 % of them out of reach; 2-core machine, shared):

- reachable demands: pinv and lsq agree (same 43.6 % flagged saturated, same mean |f|_2 of
  38.05 N), pinv to 1e-14, lsq to 1e-11;
- time per call, median: pinv 5 us on a reachable demand and 12 us (priority) / 10 us
  (uniform) on a saturating one; lsq 47 us and 200 us, p99 0.3 ms to several ms;
- saturating demands: lsq has the least raw error (mean |tau - B f| 27 against 48 priority,
  37 uniform) by construction, but spends it on yaw (6.2 N m mean error, a fifth of the yaw
  reach) and turns tau by 6 deg on average (21 deg max). Uniform pinv turns it by 0 deg but
  gives up 13 N of heave and 4.3 N m of yaw on average; priority keeps yaw (0.4 N m) and heave
  (4.2 N, as lsq: only where heave alone is beyond the vertical thrusters). Holding station in
  a current saturates surge (DESIGN 5: about 1.5 m/s), and there the vehicle must keep its depth
  and its heading into the current rather than the raw-unit norm of tau.

"lsq" stays for checking and for frames with more redundancy than the null-space step handles.

Non-finite demands (NaN, inf) return the safe state: all-zero thrust and commands,
``saturated=True``; ``allocate`` never raises on them. A thruster marked unhealthy
(``set_healthy``) gets zero thrust and the allocation is recomputed over the remaining columns;
if those no longer reach all four degrees of freedom, the unreachable part of tau is dropped
(least squares) and the allocation reports ``saturated``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Sequence

import numpy as np

from autopilot.model import Frame
from autopilot.scalars import isfinite

Vec4 = tuple[float, float, float, float]
Row = tuple[int, float, float, float, float]           # thruster i and its row of B+
Member = tuple[int, float, float, bool]                # thruster i, v_i, 1 / v_i, v_i > 0
Group = tuple[int, tuple[Member, ...], tuple[tuple[int, int], ...]]   # b, members, pairs
Level = tuple[tuple[Row, ...], tuple[int, ...], tuple[int, ...], tuple[Group, ...]]

METHODS = ("pinv", "lsq")
DESATURATIONS = ("priority", "uniform")
#: Priority levels for ``desaturation="priority"`` (axis indices into [X, Y, Z, N]): heave, then
#: yaw, then surge and sway scaled together.
PRIORITY_LEVELS: tuple[tuple[int, ...], ...] = ((2,), (3,), (0, 1))
UNIFORM_LEVELS: tuple[tuple[int, ...], ...] = ((0, 1, 2, 3),)

LSQ_REGULARISATION: Final = 1e-6    # weight of the |f| block under B: toward small thrust
_ZERO_COEFF: Final = 1e-12          # pseudo-inverse entries below this (relative) are exact zeros
_RESIDUAL_TOL: Final = 1e-9         # pinv: |tau - B f|_inf above this * (1 + |tau|_inf): missed
_LSQ_RESIDUAL_TOL: Final = 1e-7     # the same for lsq (BVLS + the regularisation bias)


@dataclass(slots=True)
class Allocation:
    """One allocation: per-thruster thrust (N) and command, in the frame's thruster order."""

    thrust_n: tuple[float, ...]
    commands: tuple[float, ...]             # normalised, in [-1, 1]
    tau_achieved: Vec4                      # B f
    saturated: bool                         # the demand was not achievable within the limits

    def __init__(self, thrust_n: tuple[float, ...], commands: tuple[float, ...],
                 tau_achieved: Vec4, saturated: bool) -> None:
        # spelled out: compiled, it is native code (autopilot/messages.py says why)
        self.thrust_n = thrust_n
        self.commands = commands
        self.tau_achieved = tau_achieved
        self.saturated = saturated


def _groups(B: np.ndarray) -> list[list[int]]:
    """Columns of B in groups that share no row (connected components through common axes)."""
    n = B.shape[1]
    nz = np.abs(B) > 1e-12 * max(1.0, float(np.abs(B).max()))
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for k in range(B.shape[0]):
        cols = np.flatnonzero(nz[k])
        for c in cols[1:]:
            parent[root(int(c))] = root(int(cols[0]))
    out: dict[int, list[int]] = {}
    for c in range(n):
        out.setdefault(root(c), []).append(c)
    return list(out.values())



Line = tuple[float, float, float]                      # lo, hi, m: t in [lo + m s, hi + m s]
Lines = list[tuple[int, list[Line]]]                   # per redundant group b, its lines


def _group_lines(groups: tuple[Group, ...], g: list[float], R: list[float],
                 lower: tuple[float, ...], upper: tuple[float, ...],
                 s: float) -> tuple[Lines, float]:
    """Per redundant group, the lines (lo_i + m_i s, hi_i + m_i s) between which its null-space
    shift t must lie for thruster i to fit; and the level's scale s lowered until some t fits."""
    inf = math.inf
    lines: Lines = []
    for b, members, pairs in groups:
        ls: list[Line] = []
        top = -inf
        bottom = inf
        for i, _, inv, positive in members:
            m = -g[i] * inv
            if positive:
                lo = (lower[i] - R[i]) * inv
                hi = (upper[i] - R[i]) * inv
            else:
                hi = (lower[i] - R[i]) * inv
                lo = (upper[i] - R[i]) * inv
            ls.append((lo, hi, m))
            if lo + m > top:
                top = lo + m
            if hi + m < bottom:
                bottom = hi + m
        lines.append((b, ls))
        if top > bottom:           # no t at s = 1: each pair of lines bounds s
            for p, q in pairs:
                lo_p, hi_p, m_p = ls[p]
                lo_q, hi_q, m_q = ls[q]
                if m_p > m_q:
                    x = (hi_q - lo_p) / (m_p - m_q)
                elif m_q > m_p:
                    x = (hi_p - lo_q) / (m_q - m_p)
                else:
                    continue
                if x < s:
                    s = x
    return lines, s


def _least_shifts(lines: Lines, s: float, t: list[float]) -> None:
    """In each redundant group, the t closest to 0 (least |f|) among those that fit at s."""
    inf = math.inf
    for b, ls in lines:
        top = -inf
        bottom = inf
        for lo, hi, m in ls:
            ms = m * s
            if lo + ms > top:
                top = lo + ms
            if hi + ms < bottom:
                bottom = hi + ms
        if top > bottom:           # empty by rounding only: the middle, then clipped
            t[b] = 0.5 * (top + bottom)
        else:
            t[b] = top if top > 0.0 else (bottom if bottom < 0.0 else 0.0)


def _clip(f: list[float], lower: tuple[float, ...], upper: tuple[float, ...]) -> list[float]:
    """The bounds hold exactly, whatever the rounding before."""
    return [lo if x < lo else (up if x > up else x) for x, lo, up in zip(f, lower, upper)]


def _row(i: int, p: np.ndarray, axes: Sequence[int]) -> Row:
    """Thruster i's row of B+ (``p``), the axes outside ``axes`` zeroed."""
    c0, c1, c2, c3 = (float(p[k]) if k in axes else 0.0 for k in range(4))
    return (i, c0, c1, c2, c3)


def _pairs(k: int) -> tuple[tuple[int, int], ...]:
    return tuple((p, q) for p in range(k) for q in range(p + 1, k))


class Allocator:
    """Maps a 4-DOF demand tau = [X, Y, Z, N] (N, N, N, N m) to thruster thrusts and commands.

    ``method`` is "pinv" (default) or "lsq"; ``healthy`` (one bool per thruster, default all
    healthy) removes failed thrusters; ``desaturation`` ("priority" or "uniform") chooses how
    "pinv" scales a demand it cannot reach. See the module docstring for the trade-offs.
    """

    _healthy: tuple[bool, ...]
    _rows: tuple[Row, ...]
    _levels: tuple[Level, ...]
    _nulls: tuple[tuple[Member, ...], ...]
    _lsq_idx: tuple[int, ...]
    _lsq_A: np.ndarray | None
    _lsq_B: np.ndarray | None
    _lsq_bounds: tuple[np.ndarray, np.ndarray] | None

    def __init__(self, frame: Frame, method: str = "pinv", healthy: Sequence[bool] | None = None,
                 *, desaturation: str = "priority") -> None:
        if method not in METHODS:
            raise ValueError(f"unknown allocation method {method!r}: use one of {METHODS}")
        if desaturation not in DESATURATIONS:
            raise ValueError(f"unknown desaturation {desaturation!r}: use one of {DESATURATIONS}")
        if not frame.thrusters:
            raise ValueError(f"frame {frame.name!r} has no thrusters")
        self.frame = frame
        self.method = method
        self.desaturation = desaturation
        n = len(frame.thrusters)
        self._n = n
        self._lower = tuple(-float(t.curve.max_reverse_n) for t in frame.thrusters)
        self._upper = tuple(float(t.curve.max_forward_n) for t in frame.thrusters)
        self._cols = tuple(tuple(float(c) for c in t.column) for t in frame.thrusters)
        self._curves = [t.curve for t in frame.thrusters]
        self._zero = (0.0,) * n
        self.set_healthy(healthy)

    # ------------------------------------------------------------ configuration

    @property
    def healthy(self) -> tuple[bool, ...]:
        return self._healthy

    def set_healthy(self, healthy: Sequence[bool] | None) -> None:
        """Mark thrusters failed (False) or back (True); None: all healthy. The failed ones get
        zero thrust and the allocation is recomputed over the healthy columns."""
        mask = (True,) * self._n if healthy is None else tuple(bool(h) for h in healthy)
        if len(mask) != self._n:
            raise ValueError(f"healthy has {len(mask)} entries, frame {self.frame.name!r} "
                             f"has {self._n} thrusters")
        self._healthy = mask
        idx = [i for i, h in enumerate(mask) if h]
        self._lsq_idx = tuple(idx)
        B = np.array(self._cols, dtype=float).T[:, idx]          # 4 x n_healthy
        levels = PRIORITY_LEVELS if self.desaturation == "priority" else UNIFORM_LEVELS
        if not idx:
            self._rows = ()
            self._levels = ()
            self._nulls = ()
            self._lsq_A = None
            self._lsq_B = None
            self._lsq_bounds = None
            return
        P = np.linalg.pinv(B)                                     # n_healthy x 4
        P[np.abs(P) < _ZERO_COEFF * max(1.0, float(np.abs(P).max()))] = 0.0
        # Independent thruster groups (no axis in common; vectored6: the four horizontal and the
        # two vertical thrusters) and, where a group's null space is one-dimensional, its unit
        # null vector v: f + t v gives the same tau for every t.
        nulls: list[tuple[tuple[int, float, float, bool], ...]] = []
        null_of = [-1] * self._n
        for group in _groups(B):
            Bg = B[:, group]
            _, sv, vt = np.linalg.svd(Bg)
            rank = int(np.sum(sv > 1e-9 * max(1.0, float(sv.max()))))
            if len(group) - rank != 1:
                continue          # no redundancy, or more than one direction of it: min-norm only
            v = vt[-1]
            v = v / np.abs(v).max()
            members = tuple((idx[group[c]], float(v[c]), 1.0 / float(v[c]), bool(v[c] > 0.0))
                            for c in range(len(group)) if abs(v[c]) > 1e-9)
            for i, *_ in members:
                null_of[i] = len(nulls)
            nulls.append(members)
        self._nulls = tuple(nulls)
        self._rows = tuple(_row(i, P[r], range(4)) for r, i in enumerate(idx))
        built: list[Level] = []
        for axes in levels:
            rows: list[Row] = []
            for r, i in enumerate(idx):
                row = _row(i, P[r], axes)
                if any(row[1:]):
                    rows.append(row)
            if rows:
                plain = tuple(r[0] for r in rows if null_of[r[0]] < 0)
                touched = sorted({null_of[r[0]] for r in rows if null_of[r[0]] >= 0})
                groups = tuple((b, self._nulls[b], _pairs(len(self._nulls[b]))) for b in touched)
                built.append((tuple(rows), tuple(r[0] for r in rows), plain, groups))
        self._levels = tuple(built)
        reg = LSQ_REGULARISATION * np.eye(len(idx))
        self._lsq_B = B
        self._lsq_A = np.vstack([B, reg])
        self._lsq_bounds = (np.array([self._lower[i] for i in idx]),
                            np.array([self._upper[i] for i in idx]))

    # ------------------------------------------------------------ allocation

    def allocate(self, tau: Sequence[float]) -> Allocation:
        """Allocate tau = [X, Y, Z, N]. Non-finite tau: all-zero commands, saturated (never
        raises); a tau that is not four numbers is a ValueError."""
        X, Y, Z, N = tau
        if not (isfinite(X) and isfinite(Y) and isfinite(Z) and isfinite(N)):
            zeros = self._zero
            return Allocation(zeros, zeros, (0.0, 0.0, 0.0, 0.0), True)
        X, Y, Z, N = float(X), float(Y), float(Z), float(N)
        if self.method == "pinv":
            f, scaled = self._pinv(X, Y, Z, N)
            tol = _RESIDUAL_TOL
        else:
            f, scaled = self._lsq(X, Y, Z, N)
            tol = _LSQ_RESIDUAL_TOL
        ax = ay = az = an = 0.0
        for (b0, b1, b2, b3), x in zip(self._cols, f):
            if x:
                ax += b0 * x
                ay += b1 * x
                az += b2 * x
                an += b3 * x
        big = max(abs(X), abs(Y), abs(Z), abs(N))
        residual = max(abs(X - ax), abs(Y - ay), abs(Z - az), abs(N - an))
        saturated = scaled or residual > tol * (1.0 + big)
        commands = tuple([c.command(x) for c, x in zip(self._curves, f)])
        return Allocation(tuple(f), commands, (ax, ay, az, an), saturated)

    def _pinv(self, X: float, Y: float, Z: float, N: float) -> tuple[list[float], bool]:
        lower, upper = self._lower, self._upper
        n = self._n
        # Fast path: the min-norm solution B+ tau fits the box. Then it is the answer of every
        # level scheme below (all scales 1, null shifts 0), and the least-|f| exact one.
        f = [0.0] * n
        fits = True
        for i, c0, c1, c2, c3 in self._rows:
            x = c0 * X + c1 * Y + c2 * Z + c3 * N
            f[i] = x
            if x > upper[i] or x < lower[i]:
                fits = False
        if fits:
            return f, False
        return self._desaturate(X, Y, Z, N)

    def _desaturate(self, X: float, Y: float, Z: float, N: float) -> tuple[list[float], bool]:
        """Level by level: the largest scale s in [0, 1] of the level's B+ tau_l for which some
        null-space shift t v of each redundant group fits every thruster, then the least |t|."""
        lower, upper = self._lower, self._upper
        n = self._n
        R = [0.0] * n                      # row-space part of f: sum over levels of s B+ tau_l
        t = [0.0] * len(self._nulls)       # null-space coordinate of each redundant group
        scaled = False
        for rows, touched, plain, groups in self._levels:
            g = [0.0] * n
            for i, c0, c1, c2, c3 in rows:
                g[i] = c0 * X + c1 * Y + c2 * Z + c3 * N
            s = 1.0
            for i in plain:                # thrusters outside any null vector: a ratio test
                gi = g[i]
                if gi > 0.0:
                    room = upper[i] - R[i]
                    if gi > room and room < s * gi:
                        s = room / gi
                elif gi < 0.0:
                    room = lower[i] - R[i]
                    if gi < room and room > s * gi:
                        s = room / gi
            lines, s = _group_lines(groups, g, R, lower, upper, s)
            if s < 1.0:
                scaled = True
                if s < 0.0:                # rounding of a level before left f a hair past a bound
                    s = 0.0
                for i in touched:
                    R[i] += s * g[i]
            else:
                for i in touched:
                    R[i] += g[i]
            _least_shifts(lines, s, t)
        for b, members in enumerate(self._nulls):
            tb = t[b]
            if tb:
                for i, v, _, _ in members:
                    R[i] += tb * v
        return _clip(R, lower, upper), scaled

    def _lsq(self, X: float, Y: float, Z: float, N: float) -> tuple[list[float], bool]:
        f = [0.0] * self._n
        if self._lsq_A is None:
            return f, False                 # no healthy thruster: the residual check flags it
        from scipy.optimize import lsq_linear

        B = self._lsq_B
        tau = np.array((X, Y, Z, N))
        try:
            # Pass 1: the least |B f - tau| over the box (BVLS, exact active set). Status 3: the
            # unconstrained min-norm solution fits the box, so it is already the answer.
            res = lsq_linear(B, tau, bounds=self._lsq_bounds, method="bvls")
            x = res.x
            if res.status != 3:
                # Pass 2, the tie-break: the achieved tau1 = B f is unique, the f reaching it
                # may not be; among those, the smallest |f| (regularisation block under B). The
                # target is reachable, so the residual rows stay small and the weak block is
                # well conditioned; its bias on tau is ~lambda^2 relative.
                b = np.zeros(self._lsq_A.shape[0])
                b[:4] = B @ x
                x = lsq_linear(self._lsq_A, b, bounds=self._lsq_bounds, method="bvls").x
        except Exception:                   # numerical failure: the safe state
            return f, True
        if not np.all(np.isfinite(x)):
            return [0.0] * self._n, True
        for i, xi in zip(self._lsq_idx, x.tolist()):
            f[i] = xi
        return _clip(f, self._lower, self._upper), False
