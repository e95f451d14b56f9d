"""The 3-D mission reference: ``DubinsLegs``, successive Dubins paths (guidance/dubins.py)
through waypoints, with a depth profile and a time-optimal speed profile.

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

from autopilot.guidance.dubins import DubinsPath
from autopilot.messages import Reference
from autopilot.model import ssa

_sin = math.sin
_cos = math.cos
_sqrt = math.sqrt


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
        legs, junctions, stops = _plan(wps, self.headings, rho, vmax, vz, amax)
        self.paths = [leg.get("path") for leg in legs]
        self.length_m = legs[-1]["s1"]
        active = [leg for leg in legs if leg["kind"] != "0"]
        pieces = _speed_profile(active, junctions, stops, self.length_m, amax)
        self.duration_s = pieces[-1][0]
        self._tp = pieces
        self._t0 = [p[0] for p in pieces]
        self._s_tp = [p[1] for p in pieces]     # arc length at each piece's start (_time_at)
        gp = _geometry_table(active, wps[0], self.headings[0])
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
                out.append(dirs[k - 1] + 0.5 * ssa(dirs[k] - dirs[k - 1]))
        return out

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


# ---- DubinsLegs' construction: the plan, the speed profile, the geometry table

def _plan(wps, headings, rho, vmax, vz, amax):
    """The legs between successive waypoints, kind "h" (Dubins path), "v" (vertical) or "0"
    (nothing to do), each with its arc-length span [s0, s1], depth slope, speed limit and
    acceleration; and the junctions between consecutive active legs: the depth blends
    (s, half-width b, speed cap inside the blend, dslope, z at the joint) and the indices into
    the active legs of those preceded by a full stop."""
    eps = 1e-9 * max(1.0, rho)
    legs = []
    psi = headings[0]
    for k in range(len(wps) - 1):
        (x0, y0, z0, _), (x1, y1, z1, _) = wps[k], wps[k + 1]
        path = DubinsPath((x0, y0, psi), (x1, y1, headings[k + 1]), rho)
        if path.length_m > eps:
            legs.append(dict(kind="h", path=path, length=path.length_m, z0=z0, z1=z1,
                             slope=(z1 - z0) / path.length_m, psi=psi))
            psi = path.end_pose[2]
        elif abs(z1 - z0) > eps:
            legs.append(dict(kind="v", x=x1, y=y1, length=abs(z1 - z0), z0=z0, z1=z1,
                             slope=math.copysign(1.0, z1 - z0), psi=psi))
        else:
            legs.append(dict(kind="0", length=0.0, psi=psi, z0=z0, z1=z1))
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
    active = [leg for leg in legs if leg["kind"] != "0"]
    junctions = []
    stops = set()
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
    return legs, junctions, stops


def _speed_profile(active, junctions, stops, length_m, amax):
    """The time pieces (t0, s0, v0, a), s = s0 + v0 tau + a tau^2 / 2, of the time-optimal
    speed from rest to rest: speed regions (s0, length, limit, accel or None for constant
    speed) over the active legs and the blends, a forward and a backward pass for the speeds
    at their boundaries, then trapezoids (or triangles) within each region. The last piece
    is at rest at the end; its t0 is the duration."""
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
    pieces.append((t, length_m, 0.0, 0.0))               # at rest at the end
    return pieces


def _geometry_table(active, first_wp, first_heading):
    """Geometry and depth pieces over s, one table for one bisect per call:
    (s, x, y, psi, sin psi, cos psi, kappa, horizontal 1 or 0, z, dz/ds, d2z/ds2)."""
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
            x, y, p, k = path.pose_on_segment(c, 0.5 * (c + c_next))
            z, dz, ddz = _depth(leg, c, 0.5 * (c + c_next))
            gp.append((s0 + c, x, y, p, _sin(p), _cos(p), k, 1.0, z, dz, ddz))
    if not gp:                      # nothing to fly: hold the first waypoint
        x, y, z, _ = first_wp
        gp.append((0.0, x, y, first_heading, 0.0, 0.0, 0.0, 0.0, z, 0.0, 0.0))
    return gp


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
