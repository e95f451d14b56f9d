"""A mission as a time-parameterised reference: Dubins paths between waypoints, holds, surfacing.

Items (MAVLink mission items, item 0 = home, not flown, as ArduPilot does) become segments:
- runs of NAV_WAYPOINT: one ``DubinsLegs`` from the pose where the run starts (heading at a
  waypoint from param4, else the bisector of the legs; CONDITION_YAW fixes the next one);
- NAV_LOITER_TIME: the path to its point, then a hold for param1 seconds; NAV_LOITER_UNLIM: a
  hold that never ends; CONDITION_DELAY: a hold of param1 seconds where the vehicle is;
- NAV_RETURN_TO_LAUNCH and NAV_LAND: surface (climb at the vertical rate, holding x, y, psi);
- DO_CHANGE_SPEED: the speed of the segments that follow (param2, m/s).
Time runs from the mission start; ``item_at(t)`` says which item is being flown, for
MISSION_CURRENT and MISSION_ITEM_REACHED. Pure: no clock, no I/O.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

from autopilot.geodesy import HomeFrame
from autopilot.guidance.dubins_legs import DubinsLegs
from autopilot.guidance.trajectory import Hold
from autopilot.messages import Reference

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
CONDITION_DELAY = 112
CONDITION_YAW = 115
DO_CHANGE_SPEED = 178
SURFACE_COMMANDS = (NAV_RETURN_TO_LAUNCH, NAV_LAND)
ZERO4 = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PlanSettings:
    speed_mps: float = 0.5
    turn_radius_m: float = 1.0
    vertical_rate_mps: float = 0.3
    accel_mps2: float = 0.2


@dataclass
class Segment:
    t0: float
    t1: float                       # math.inf for a hold without end
    reference: object               # callable: t since the segment start -> Reference


class _Surface:
    """Climb to the surface at ``rate`` m/s from ``eta``, then stay there."""

    def __init__(self, eta, rate: float):
        self.eta, self.rate = eta, rate
        self.duration_s = max(0.0, eta[2]) / rate

    def __call__(self, t: float) -> Reference:
        x, y, z, psi = self.eta
        if t >= self.duration_s:
            return Reference((x, y, 0.0, psi), ZERO4, ZERO4)
        return Reference((x, y, z - self.rate * t, psi), (0.0, 0.0, -self.rate, 0.0), ZERO4)


class MissionPlan:
    def __init__(self, items, home: HomeFrame, start_eta, settings: PlanSettings):
        """``items``: objects with seq, command, param1-4, x (lat degE7), y (lon degE7),
        z (alt m, <= 0 under water); item 0 is home and is skipped."""
        self.home = home
        self.settings = settings
        self.segments: list[Segment] = []
        self.item_ends: list[tuple[float, int]] = []
        self.ends_at_surface = False
        self._build([it for it in items if it.seq > 0], tuple(start_eta))
        # item_at's order, sorted once here: _build sorts item_ends only when it runs to the
        # end (a LOITER_UNLIM or a surfacing item stops it), and ``reached`` keeps that order
        self._ends_sorted = sorted(self.item_ends)
        self.duration_s = self._t_end
        self._starts = [s.t0 for s in self.segments]
        self.first_seq = items[1].seq if len(items) > 1 else 0

    def _ned(self, item):
        north, east, _ = self.home.to_ned(item.x * 1e-7, item.y * 1e-7)
        return north, east, -item.z

    @property
    def _t_end(self) -> float:
        return self.segments[-1].t1 if self.segments else 0.0

    def _append(self, ref, duration: float, ends: list[tuple[float, int]]) -> None:
        """A segment after the last; ``ends``: (time into it, seq) of the items it completes."""
        t0 = self._t_end
        self.segments.append(Segment(t0, t0 + duration, ref))
        self.item_ends.extend((t0 + dt, seq) for dt, seq in ends)

    def _flush(self, pose, run: list, speed: float):
        """Fly the pending waypoint run from ``pose``; return the pose at its end."""
        if not run:
            return pose
        s = self.settings
        waypoints = [(pose[0], pose[1], pose[2], pose[3])] + [w for w, _ in run]
        legs = DubinsLegs(waypoints, s.turn_radius_m, speed, s.vertical_rate_mps, s.accel_mps2)
        self._append(legs, legs.duration_s, [(t_end, seq) for t_end, (_, seq) in
                                             zip(legs.leg_end_times_s, run) if seq is not None])
        end = legs(legs.duration_s).eta_d
        run.clear()
        return end

    def _build(self, items, pose) -> None:
        speed = self.settings.speed_mps
        run: list = []
        next_yaw = None
        for it in items:
            cmd = it.command
            if cmd == NAV_WAYPOINT:
                yaw = next_yaw if next_yaw is not None else (
                    None if not math.isfinite(it.param4) else math.radians(it.param4))
                next_yaw = None
                run.append(((*self._ned(it), yaw), it.seq))
            elif cmd in (NAV_LOITER_TIME, NAV_LOITER_UNLIM):
                run.append(((*self._ned(it), next_yaw), None))   # reached when the hold ends
                next_yaw = None
                pose = self._flush(pose, run, speed)
                forever = cmd == NAV_LOITER_UNLIM
                hold = math.inf if forever else max(0.0, it.param1)
                self._append(Hold(pose), hold, [] if forever else [(hold, it.seq)])
                if forever:
                    return
            elif cmd == CONDITION_DELAY:
                pose = self._flush(pose, run, speed)
                delay = max(0.0, it.param1)
                self._append(Hold(pose), delay, [(delay, it.seq)])
            elif cmd == CONDITION_YAW:
                next_yaw = math.radians(it.param1)
                self.item_ends.append((self._t_end, it.seq))
            elif cmd == DO_CHANGE_SPEED:
                pose = self._flush(pose, run, speed)
                if math.isfinite(it.param2) and it.param2 > 0:
                    speed = it.param2
                self.item_ends.append((self._t_end, it.seq))
            elif cmd in SURFACE_COMMANDS:
                pose = self._flush(pose, run, speed)
                up = _Surface(pose, self.settings.vertical_rate_mps)
                self._append(up, up.duration_s, [(up.duration_s, it.seq)])
                self.ends_at_surface = True
                return
        self._flush(pose, run, speed)
        self.item_ends.sort()

    def __call__(self, t: float) -> Reference:
        if not self.segments:
            raise ValueError("an empty mission has no reference")
        i = max(0, bisect_right(self._starts, t) - 1)
        seg = self.segments[i]
        if t >= seg.t1 and i == len(self.segments) - 1:
            return seg.reference(seg.t1 - seg.t0) if math.isfinite(seg.t1) else \
                seg.reference(t - seg.t0)
        return seg.reference(t - seg.t0)

    def reached(self, t_prev: float, t: float) -> list[int]:
        """Items completed in (t_prev, t]."""
        return [seq for t_end, seq in self.item_ends if t_prev < t_end <= t]

    def item_at(self, t: float) -> int:
        """The item being flown at time t (the first not yet completed)."""
        for t_end, seq in self._ends_sorted:
            if t < t_end:
                return seq
        return self.item_ends[-1][1] if self.item_ends else self.first_seq

    def ended(self, t: float) -> bool:
        return t >= self.duration_s
