"""Survey missions for the ROV: a lawnmower (comb) of passes over a rectangle, or the paper's
comb cruise (Eq. 45 shape), as MAVLink mission items; and a preview of the Dubins path the
autopilot will fly through them.

Geometry (DESIGN 2): local NED around the origin (the home on the water surface), x north,
y east, depth positive down; headings from north, clockwise. Mission items carry
MAV_FRAME_GLOBAL_RELATIVE_ALT (3) with the altitude = -depth (<= 0 under water). Latitude and
longitude are rounded to 1e-7 deg, the resolution of MISSION_ITEM_INT, so the file, the wire
and the vehicle hold the same numbers.

The rectangle: one corner at ``offset`` (north, east metres from the origin), passes parallel to
``heading`` of length ``height`` (the along-track side), stepping ``spacing`` to starboard
across ``width`` (the cross-track side). At heading 0 ``height`` runs north and ``width`` east.
The last pass lies on the far side even when ``width`` is not a multiple of ``spacing``, so the
passes cover the rectangle. Passes alternate in direction; each pass endpoint carries the pass
heading in param4, so the Dubins path between the end of one pass and the start of the next
is a U-turn of the turn radius (a semicircle when spacing = 2 x turn radius, a bulb when less).

Depth: constant (``depth``) or the terrain profile of Eq. 45, z = 6 - 4 cos(0.1 pi)
+ 5 sin(0.1 pi x) + 4 cos(0.1 pi y) (x, y NED metres from the origin), sampled along every
pass every ``terrain_step`` metres (the autopilot interpolates depth linearly between
waypoints) and clamped to [min_depth, max_depth] (the profile goes above the surface for some
x, y beyond the paper's 4 m x 5 m area).

Mission: item 0 home; DO_CHANGE_SPEED when a speed is given; the first waypoint is the start of
the first pass at its depth (the vehicle dives on its way there: the autopilot limits the
vertical rate to WPNAV_SPEED_DN); the passes; NAV_LAND (= surface, ArduSub) at the last point
when asked.

The comb preset is Eq. 45 read as waypoints: the dive from the surface at the origin to
(0, 1) at 6 m, passes x 0 -> 4 at y = 1, 3, 5 joined by semicircles of radius 1 m (right, then
left: Eq. 45's two half turns), the terrain profile, 0.2 m/s along the passes, the climb to the
surface at (4, 5).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.geodesy import HomeFrame
from autopilot.guidance.dubins_legs import DubinsLegs
from autopilot.guidance.mission import (NAV_LOITER_TIME, NAV_LOITER_UNLIM, NAV_WAYPOINT,
                                        SURFACE_COMMANDS, MissionPlan, PlanSettings)
from autopilot.guidance.trajectory import Hold
from autopilot.core.mission_items import MissionItem as HeldItem    # the vehicle's, as held
from gcs_scripts import figures
from gcs_scripts.mission_files import (
    CMD_DO_CHANGE_SPEED, CMD_NAV_LAND, CMD_NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, FRAME_MISSION,
    GLOBAL_FRAMES, MissionItem, home_item, renumber)
from gcs_scripts.mission_wire import wire_xy

HOME = (36.07, 120.38)          # config/scenarios/*.yaml home (Qingdao)
POSITION_COMMANDS = (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LOITER_UNLIM)   # a Dubins run's points
NAN = float("nan")

# Eq. 45's terrain (erratum 8.9: the offset makes z continuous with the 6 m dive at t = 30 s)
TERRAIN_K = 0.1 * math.pi
TERRAIN_OFFSET = 6.0 - 4.0 * math.cos(TERRAIN_K)

# autopilot defaults used by the preview (config/autopilot.yaml: WP_RADIUS_M, WPNAV_SPEED,
# WPNAV_SPEED_UP/DN, WPNAV_ACCEL)
DEFAULT_TURN_RADIUS_M = 1.0
DEFAULT_SPEED_MPS = 0.5
DEFAULT_VERTICAL_RATE_MPS = 0.3
DEFAULT_ACCEL_MPS2 = 0.2


def terrain_depth(x: float, y: float) -> float:
    """Eq. 45's terrain-following depth (m, positive down) at NED (x, y) metres from home."""
    return TERRAIN_OFFSET + 5.0 * math.sin(TERRAIN_K * x) + 4.0 * math.cos(TERRAIN_K * y)


@dataclass(frozen=True)
class Survey:
    """A lawnmower over a rectangle; see the module docstring for the geometry."""

    width_m: float
    height_m: float
    spacing_m: float
    heading_deg: float = 0.0
    offset_ned: tuple = (0.0, 0.0)
    depth_m: float | None = 5.0          # None: the terrain profile
    terrain_step_m: float = 1.0
    min_depth_m: float = 0.5
    max_depth_m: float = 100.0
    turn_radius_m: float = DEFAULT_TURN_RADIUS_M
    speed_mps: float | None = None       # None: no DO_CHANGE_SPEED (the vehicle's WPNAV_SPEED)
    surface_at_end: bool = False

    def __post_init__(self):
        for name in ("width_m", "height_m", "spacing_m", "terrain_step_m", "turn_radius_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name.removesuffix('_m').replace('_', '-')} must be > 0, "
                                 f"got {v}")
        if self.depth_m is not None and not (math.isfinite(self.depth_m)
                                             and 0.0 <= self.depth_m <= self.max_depth_m):
            raise ValueError(f"depth must lie in [0, {self.max_depth_m}] m, got {self.depth_m}")
        if self.speed_mps is not None and not (math.isfinite(self.speed_mps)
                                               and self.speed_mps > 0):
            raise ValueError(f"speed must be > 0, got {self.speed_mps}")
        if not 0.0 <= self.min_depth_m <= self.max_depth_m:
            raise ValueError("need 0 <= min-depth <= max-depth")

    # ------------------------------------------------------------------------ geometry
    def cross_offsets(self) -> list[float]:
        n = int(math.floor(self.width_m / self.spacing_m + 1e-9))
        out = [k * self.spacing_m for k in range(n + 1)]
        if self.width_m - out[-1] > 1e-6 * max(1.0, self.width_m):
            out.append(self.width_m)          # a last pass on the far side
        return out

    def corners(self) -> list[tuple[float, float]]:
        """The rectangle's corners (north, east), in order."""
        h = math.radians(self.heading_deg)
        u, v = (math.cos(h), math.sin(h)), (-math.sin(h), math.cos(h))
        x0, y0 = self.offset_ned
        return [(x0 + a * u[0] + c * v[0], y0 + a * u[1] + c * v[1])
                for a, c in ((0, 0), (self.height_m, 0), (self.height_m, self.width_m),
                             (0, self.width_m))]

    def passes(self) -> list[tuple[tuple[float, float], tuple[float, float], float]]:
        """[(start (n, e), end (n, e), heading rad)] in flying order."""
        h = math.radians(self.heading_deg)
        u, v = (math.cos(h), math.sin(h)), (-math.sin(h), math.cos(h))
        x0, y0 = self.offset_ned
        out = []
        for k, c in enumerate(self.cross_offsets()):
            a0, a1 = (0.0, self.height_m) if k % 2 == 0 else (self.height_m, 0.0)
            p0 = (x0 + a0 * u[0] + c * v[0], y0 + a0 * u[1] + c * v[1])
            p1 = (x0 + a1 * u[0] + c * v[0], y0 + a1 * u[1] + c * v[1])
            out.append((p0, p1, h if k % 2 == 0 else h + math.pi))
        return out

    def depth_at(self, x: float, y: float) -> float:
        d = self.depth_m if self.depth_m is not None else terrain_depth(x, y)
        return min(max(d, self.min_depth_m), self.max_depth_m)

    def waypoints(self) -> list[tuple[float, float, float, float]]:
        """NED waypoints (north, east, depth, heading rad) along the passes."""
        out = []
        for (xa, ya), (xb, yb), psi in self.passes():
            if self.depth_m is None:          # terrain: samples along the pass
                n = max(1, int(math.ceil(self.height_m / self.terrain_step_m - 1e-9)))
            else:
                n = 1
            for i in range(n + 1):
                f = i / n
                x, y = xa + f * (xb - xa), ya + f * (yb - ya)
                out.append((x, y, self.depth_at(x, y), psi))
        return out

    # ------------------------------------------------------------------------ mission
    def items(self, origin=HOME) -> list[MissionItem]:
        return mission_items(self.waypoints(), origin, self.speed_mps, self.surface_at_end)


def comb_preset(speed_mps: float = 0.2, turn_radius_m: float = 1.0, terrain_step_m: float = 0.5,
                surface_at_end: bool = True, depth_m: float | None = None) -> Survey:
    """Eq. 45's comb cruise as a survey (the module docstring)."""
    return Survey(width_m=4.0, height_m=4.0, spacing_m=2.0, heading_deg=0.0,
                  offset_ned=(0.0, 1.0), depth_m=depth_m, terrain_step_m=terrain_step_m,
                  min_depth_m=0.5, turn_radius_m=turn_radius_m, speed_mps=speed_mps,
                  surface_at_end=surface_at_end)


def _latlon(home: HomeFrame, x: float, y: float) -> tuple[float, float]:
    lat, lon, _ = home.to_geodetic(x, y)
    return round(lat * 1e7) / 1e7, round(lon * 1e7) / 1e7


def mission_items(waypoints, origin=HOME, speed_mps: float | None = None,
                  surface_at_end: bool = False) -> list[MissionItem]:
    """Mission items from NED waypoints [(north, east, depth, heading rad or None)]."""
    home = HomeFrame(float(origin[0]), float(origin[1]), 0.0)
    items = [home_item(origin[0], origin[1], 0.0)]
    if speed_mps is not None:
        # param1 1 = ground speed (ArduSub treats both alike), param3 -1 = throttle unchanged
        items.append(MissionItem(0, 0, FRAME_MISSION, CMD_DO_CHANGE_SPEED,
                                 1.0, float(speed_mps), -1.0, 0.0, 0.0, 0.0, 0.0, 1))
    for x, y, depth, psi in waypoints:
        lat, lon = _latlon(home, x, y)
        yaw = NAN if psi is None else round(math.degrees(psi) % 360.0, 6) % 360.0
        items.append(MissionItem(0, 0, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_WAYPOINT,
                                 0.0, 0.0, 0.0, yaw, lat, lon, -float(depth) + 0.0, 1))
    if surface_at_end:
        x, y = (waypoints[-1][0], waypoints[-1][1]) if waypoints else (0.0, 0.0)
        lat, lon = _latlon(home, x, y)
        items.append(MissionItem(0, 0, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_LAND,
                                 0.0, 0.0, 0.0, NAN, lat, lon, 0.0, 1))
    return renumber(items)


# ------------------------------------------------------------------------------ preview

@dataclass
class PreviewTrack:
    """What the preview draws: sampled path (north, east, depth) arrays, waypoints, figures."""

    x: list
    y: list
    z: list
    waypoints: list            # (seq, north, east, depth)
    length_m: float            # horizontal path length
    duration_s: float          # at the planned speeds and rates, from rest to rest
    speeds_mps: list           # the horizontal speeds flown (default, then DO_CHANGE_SPEED)


def held_items(items) -> list[HeldItem]:
    """``items`` as the vehicle holds them once uploaded: seq = position in the list (what
    ``upload`` sends), x, y as MISSION_ITEM_INT carries them (degE7 for global frames). A
    waypoint or loiter in a frame without latitude / longitude is refused, as the vehicle
    refuses it (ValueError)."""
    out = []
    for seq, it in enumerate(items):
        if seq > 0 and it.command in POSITION_COMMANDS and it.frame not in GLOBAL_FRAMES:
            raise ValueError(f"item {seq}: frame {it.frame} has no latitude / longitude; the "
                             "vehicle flies waypoints and loiters in global frames only")
        x, y = wire_xy(it)
        out.append(HeldItem(seq, it.frame, it.command, it.current, it.autocontinue, it.param1,
                            it.param2, it.param3, it.param4, x, y, float(it.z)))
    return out


def plan_track(items, turn_radius_m: float = DEFAULT_TURN_RADIUS_M,
               speed_mps: float = DEFAULT_SPEED_MPS,
               vertical_rate_mps: float = DEFAULT_VERTICAL_RATE_MPS,
               accel_mps2: float = DEFAULT_ACCEL_MPS2, start=(0.0, 0.0, 0.0, 0.0),
               home=None) -> PreviewTrack:
    """The path the vehicle flies through ``items``: its own ``MissionPlan`` (built from the
    items as it holds them, ``held_items``), walked segment by segment: each Dubins run sampled
    in time, holds adding time only, a surfacing its point on the surface. ``start`` =
    (north, east, depth, heading rad) of the vehicle when the mission starts: by default at
    home, on the surface, heading north. ``home`` (lat, lon) defaults to item 0's position."""
    items = list(items)
    if not items:
        raise ValueError("no mission items")
    lat0, lon0 = home if home is not None else (items[0].x, items[0].y)
    held = held_items(items)
    pose = tuple(float(v) for v in start)
    plan = MissionPlan(held, HomeFrame(lat0, lon0, 0.0), pose,
                       PlanSettings(float(speed_mps), turn_radius_m, vertical_rate_mps,
                                    accel_mps2))
    tr = PreviewTrack([pose[0]], [pose[1]], [pose[2]], [], 0.0, 0.0, [])
    points = (it.seq for it in held[1:] if it.command in POSITION_COMMANDS)
    for seg in plan.segments:
        ref = seg.reference
        if isinstance(ref, DubinsLegs):
            _sample(ref, tr)
            tr.waypoints += [(next(points), n, e, d) for n, e, d, _ in ref.waypoints[1:]]
        elif not isinstance(ref, Hold):             # surfacing, where the vehicle is
            x, y, z, _ = ref(seg.t1 - seg.t0).eta_d
            tr.x.append(x)
            tr.y.append(y)
            tr.z.append(z)
            seq = next(it.seq for it in held if it.command in SURFACE_COMMANDS)
            tr.waypoints.append((seq, x, y, z))
    if plan.segments:
        last = plan.segments[-1]
        tr.duration_s = last.t1 if math.isfinite(last.t1) else last.t0   # a hold for ever
    return tr


def _sample(legs: DubinsLegs, tr: PreviewTrack) -> None:
    """A Dubins run into the track: samples in time (vertical legs included), its length and
    speed."""
    n = int(min(20000, max(200, legs.length_m / 0.02)))
    for i in range(n + 1):
        eta = legs(legs.duration_s * i / n).eta_d
        tr.x.append(eta[0])
        tr.y.append(eta[1])
        tr.z.append(eta[2])
    tr.length_m += sum(leg.length_m for leg in legs.paths if leg is not None)
    if legs.speed_mps not in tr.speeds_mps:
        tr.speeds_mps.append(legs.speed_mps)


def preview(items, path, turn_radius_m: float = DEFAULT_TURN_RADIUS_M,
            speed_mps: float = DEFAULT_SPEED_MPS,
            vertical_rate_mps: float = DEFAULT_VERTICAL_RATE_MPS,
            accel_mps2: float = DEFAULT_ACCEL_MPS2, rectangle=None, title: str | None = None,
            start=(0.0, 0.0, 0.0, 0.0)) -> PreviewTrack:
    """Write a PNG: top view (east right, north up) of the waypoints and the Dubins path the
    autopilot flies through them, and the depth profile along the path."""
    import numpy as np

    tr = plan_track(items, turn_radius_m, speed_mps, vertical_rate_mps, accel_mps2, start)
    x, y, z = np.asarray(tr.x), np.asarray(tr.y), np.asarray(tr.z)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    fig, (ax, axd) = figures.pyplot().subplots(1, 2, figsize=(13, 5.5),
                                  gridspec_kw={"width_ratios": [1, 1.4]})
    if rectangle:
        cx = [c[1] for c in rectangle] + [rectangle[0][1]]
        cy = [c[0] for c in rectangle] + [rectangle[0][0]]
        ax.plot(cx, cy, color="0.6", ls="--", lw=1, label="survey area")
    ax.plot(y, x, color="C0", lw=1.5, label=f"Dubins path (r = {turn_radius_m:g} m)")
    if tr.waypoints:
        _, wn, we, wd = zip(*tr.waypoints)
        ax.plot(we, wn, "o", color="C3", ms=4, label="waypoints")
        step = max(1, len(tr.waypoints) // 25)
        for k, (seq, n, e, _) in enumerate(tr.waypoints):
            if k % step == 0 or k == len(tr.waypoints) - 1:
                ax.annotate(str(seq), (e, n), textcoords="offset points", xytext=(4, 4),
                            fontsize=7, color="C3")
    ax.plot([start[1]], [start[0]], "k^", ms=7, label="start (home)")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("top view")

    axd.plot(s, z, color="C0", lw=1.5, label="planned depth")
    if tr.waypoints:
        # waypoint depths at their arc length: nearest sample of the path to each waypoint
        for seq, n, e, d in tr.waypoints:
            k = int(np.argmin((x - n) ** 2 + (y - e) ** 2 + (z - d) ** 2))
            axd.plot(s[k], d, "o", color="C3", ms=3)
    axd.axhline(0.0, color="C2", lw=0.8, label="surface")
    axd.invert_yaxis()
    axd.set_xlabel("horizontal distance along the path (m)")
    axd.set_ylabel("depth (m)")
    axd.grid(alpha=0.3)
    axd.legend(fontsize=8, loc="best")
    axd.set_title("depth profile")
    n_items = len(list(items))
    speeds = ", ".join(f"{v:g}" for v in tr.speeds_mps) or f"{speed_mps:g}"
    figures.save(fig, path, title or f"{n_items} items: path {tr.length_m:.1f} m, about "
                 f"{tr.duration_s:.0f} s at {speeds} m/s, turn radius {turn_radius_m:g} m", 110)
    return tr
