"""Guidance per flight mode: the reference the controller tracks, and the pilot's share of tau.

ArduSub's modes (DESIGN 3): MANUAL (sticks straight to thrust), STABILIZE (heading held, sticks
give surge, sway, heave), ALT_HOLD (depth and heading held, sticks give surge and sway and move
the depth and heading targets), POSHOLD (pose held, sticks move it), GUIDED (fly to a target),
AUTO (the mission, or the scenario's trajectory when no mission is loaded), SURFACE (climb to the
surface holding x, y, heading). Pure: time and inputs come in, a ``Guidance`` goes out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

from autopilot.guidance.dubins_legs import DubinsLegs
from autopilot.guidance.mission import MissionPlan
from autopilot.messages import Reference, Vec4
from autopilot.messages import Mode
from autopilot.scalars import ssa

MANUAL, STABILIZE, ALT_HOLD, AUTO, GUIDED, SURFACE, POSHOLD = (
    Mode.MANUAL, Mode.STABILIZE, Mode.ALT_HOLD, Mode.AUTO, Mode.GUIDED, Mode.SURFACE, Mode.POSHOLD)
ZERO4 = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PilotInput:
    """MANUAL_CONTROL scaled to [-1, 1]: x forward, y right, z down (ArduSub sends z 0..1000
    with 500 neutral and up positive), r yaw right. The vehicle's sticks come scaled by the
    pilot gain too (autopilot/core/joystick.py); ``from_manual_control`` is the unit scaling."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    r: float = 0.0
    time_s: float = -math.inf

    @classmethod
    def from_manual_control(cls, x: int, y: int, z: int, r: int, time_s: float) -> "PilotInput":
        def unit(v: float) -> float:
            return max(-1.0, min(1.0, v)) if math.isfinite(v) else 0.0
        return cls(unit(x / 1000.0), unit(y / 1000.0), unit(-(z - 500) / 500.0), unit(r / 1000.0),
                   time_s)


NO_PILOT = PilotInput()        # centred sticks (frozen: one shared, not one built a tick)


@dataclass(frozen=True)
class GuidanceSettings:
    speed_mps: float = 0.5             # WPNAV_SPEED
    accel_mps2: float = 0.2            # WPNAV_ACCEL
    climb_mps: float = 0.3             # WPNAV_SPEED_UP
    turn_radius_m: float = 1.0         # WP_RADIUS_M
    pilot_speed_mps: float = 0.5       # stick full scale in the holding modes
    pilot_yaw_rate_radps: float = 0.5
    pilot_timeout_s: float = 1.0       # sticks older than this count as centred
    tau_max: Vec4 = (100.0, 100.0, 80.0, 20.0)   # MANUAL full scale (N, N m)


class Guidance:
    """What the controller tracks (None: no controller, MANUAL) and which tau axes the pilot
    sets directly (their values in ``pilot_tau``). A plain class: built every tick, and a
    compiled ``__init__`` is native where a dataclass's is generated Python."""

    def __init__(self, reference: Reference | None,
                 pilot_axes: tuple[bool, bool, bool, bool] = (False, False, False, False),
                 pilot_tau: Vec4 = ZERO4):
        self.reference = reference
        self.pilot_axes = pilot_axes
        self.pilot_tau = pilot_tau


class ModeGuidance:
    def __init__(self, settings: GuidanceSettings,
                 scenario_reference: Callable[[float], Reference] | None = None):
        self.s = settings
        self.scenario_reference = scenario_reference
        self.mission: MissionPlan | None = None   # built by the runtime from the items
        self.mission_t0: float | None = None
        self.hold: Vec4 | None = None    # the pose a holding mode keeps
        self.target: DubinsLegs | None = None
        self.target_t0 = 0.0
        self.target_fresh = False        # set since the last mode entry (DO_REPOSITION's)
        self.yaw_goal: Vec4 | None = None   # CONDITION_YAW: (t0, psi0, turn, rate)
        self.mode: int | None = None
        self.mode_t0 = 0.0
        self.last_t: float | None = None

    def enter(self, mode: int, t: float, eta: Vec4) -> None:
        """A mode starts (or restarts): capture what it holds."""
        self.mode = mode
        self.mode_t0 = t
        self.hold = _vec4(eta)
        self.yaw_goal = None
        if mode == GUIDED and not self.target_fresh:
            self.target = None           # ArduSub: GUIDED starts holding where it is
        self.target_fresh = False
        if mode == AUTO:
            self.mission_t0 = t
        self.last_t = t

    def fly_to(self, t: float, eta: Vec4, target: Vec4) -> None:
        """GUIDED: a one-leg Dubins path from here to the target pose, then hold it."""
        s = self.s
        psi = None if not math.isfinite(target[3]) else target[3]
        self.target = DubinsLegs([_vec4(eta), (target[0], target[1], target[2], psi)],
                                 s.turn_radius_m, s.speed_mps, s.climb_mps, s.accel_mps2)
        self.target_t0 = t
        self.target_fresh = True
        self.yaw_goal = None

    def yaw_to(self, t: float, psi_now: float, goal: float, rate: float, direction: int) -> None:
        """GUIDED CONDITION_YAW: turn from ``psi_now`` to ``goal`` (rad) at ``rate`` (rad/s),
        clockwise (direction 1), counter-clockwise (-1) or the shorter way (0)."""
        two_pi = 2.0 * math.pi
        if direction > 0:
            turn = (goal - psi_now) % two_pi
        elif direction < 0:
            turn = -((psi_now - goal) % two_pi)
        else:
            turn = ssa(goal - psi_now)
        self.yaw_goal = (t, psi_now, turn, rate)

    def _yawed(self, t: float, ref: Reference, yaw_goal: Vec4) -> Reference:
        t0, psi0, turn, rate = yaw_goal
        done = min(abs(turn), rate * max(0.0, t - t0))
        r = math.copysign(rate, turn) if done < abs(turn) else 0.0
        (x, y, z, _), (vx, vy, vz, _), (ax, ay, az, _) = ref.eta_d, ref.deta_d, ref.ddeta_d
        return Reference((x, y, z, psi0 + math.copysign(done, turn)), (vx, vy, vz, r),
                         (ax, ay, az, 0.0))

    def _pilot(self, pilot: PilotInput, t: float) -> PilotInput:
        return pilot if t - pilot.time_s <= self.s.pilot_timeout_s else NO_PILOT

    def _move_hold(self, t: float, pilot: PilotInput, axes: str) -> None:
        """Sticks move the held target at pilot speed (body-frame x, y; z; yaw)."""
        dt = 0.0 if self.last_t is None else max(0.0, t - self.last_t)
        self.last_t = t
        x, y, z, psi = self._held()
        v, w = self.s.pilot_speed_mps * dt, self.s.pilot_yaw_rate_radps * dt
        if "xy" in axes:
            c, s_ = math.cos(psi), math.sin(psi)
            x += v * (c * pilot.x - s_ * pilot.y)
            y += v * (s_ * pilot.x + c * pilot.y)
        if "z" in axes:
            z = max(0.0, z + v * pilot.z)
        if "r" in axes:
            psi = psi + w * pilot.r
        self.hold = (x, y, z, psi)

    def guidance(self, t: float, eta: Vec4, pilot: PilotInput) -> Guidance:
        mode = self.mode
        pilot = self._pilot(pilot, t)
        tm = self.s.tau_max
        stick = (pilot.x * tm[0], pilot.y * tm[1], pilot.z * tm[2], pilot.r * tm[3])
        if mode == MANUAL:
            return Guidance(None, (True, True, True, True), stick)
        if mode == STABILIZE:
            self._move_hold(t, pilot, "r")
            return Guidance(_hold_ref((eta[0], eta[1], eta[2], self._held()[3])),
                            (True, True, True, False), stick)
        if mode == ALT_HOLD:
            self._move_hold(t, pilot, "zr")
            held = self._held()
            return Guidance(_hold_ref((eta[0], eta[1], held[2], held[3])),
                            (True, True, False, False), stick)
        if mode == POSHOLD:
            self._move_hold(t, pilot, "xyzr")
            return Guidance(_hold_ref(self._held()))
        if mode == SURFACE:
            return Guidance(self._surface(t))
        if mode == GUIDED:
            ref = (_hold_ref(self._held()) if self.target is None
                   else self.target(t - self.target_t0))
            yaw_goal = self.yaw_goal
            return Guidance(ref if yaw_goal is None else self._yawed(t, ref, yaw_goal))
        if mode == AUTO:
            mission, t0 = self.mission, self.mission_t0
            if mission is not None and t0 is not None:
                return Guidance(mission(t - t0))
            if self.scenario_reference is not None:
                return Guidance(self.scenario_reference(t))
        return Guidance(_hold_ref(self._held()))

    def _held(self) -> Vec4:
        """The held pose; before any mode was entered (no pose captured yet), a ValueError."""
        if self.hold is None:
            raise ValueError("guidance before any mode was entered: no pose is held")
        return self.hold

    def _surface(self, t: float) -> Reference:
        x, y, z, psi = self._held()
        climbed = self.s.climb_mps * max(0.0, t - self.mode_t0)
        if z - climbed <= 0.0:
            return _hold_ref((x, y, 0.0, psi))
        return Reference((x, y, z - climbed, psi), (0.0, 0.0, -self.s.climb_mps, 0.0), ZERO4)

    def mission_time(self, t: float) -> float | None:
        return None if self.mission_t0 is None else t - self.mission_t0


def _vec4(eta: Sequence[float]) -> Vec4:
    return (eta[0], eta[1], eta[2], eta[3])


def _hold_ref(eta: Vec4) -> Reference:
    return Reference(eta, ZERO4, ZERO4)
