"""The vehicle core's ground-station calls that steer the vehicle: the pilot's sticks
(MANUAL_CONTROL, RC_CHANNELS_OVERRIDE), guided targets (SET_POSITION_TARGET_*, DO_REPOSITION),
CONDITION_YAW, DO_CHANGE_SPEED. A mixin of ``VehicleCore`` (autopilot/core/vehicle_core.py),
which holds the state these use; the MAVLink surface decodes the messages into these calls.

ArduSub's behaviour (ArduSub/GCS_MAVLink_Sub.cpp, ArduPilot master):

- DO_REPOSITION (``handle_command_int_do_reposition``): outside GUIDED only with
  MAV_DO_REPOSITION_FLAGS_CHANGE_MODE (the command protocol refuses the rest); the destination
  is set, GUIDED entered if needed, and the destination set again after the mode change (here:
  a target set just before GUIDED is entered survives the entry, autopilot/guidance/modes.py).
  The altitude is the depth's negative (home on the surface, DESIGN 2); NaN keeps the depth.
- CONDITION_YAW (``handle_MAV_CMD_CONDITION_YAW`` -> ``set_auto_yaw_look_at_heading``): the
  heading slews at param2 deg/s (0: AUTO_YAW_SLEW_RATE, 60 deg/s) to param1, absolute or (param4
  1) relative to the heading target, clockwise (param3 1), counter-clockwise (-1) or the shorter
  way (0, absolute only; relative with 0 turns clockwise). ArduSub accepts it in any mode and it
  steers AUTO and GUIDED; here it steers GUIDED and is refused elsewhere (FAILED, with a text):
  the missions' headings come from their items.
- DO_CHANGE_SPEED (``handle_MAV_CMD_DO_CHANGE_SPEED`` -> ``wp_nav.set_speed_NE_cms``): the
  horizontal speed changes at once, mid-mission too: the rest of the mission is planned again
  from the current pose at the new speed, from the item being flown.
- SET_POSITION_TARGET_GLOBAL_INT in ALT_HOLD with z not ignored: only the depth target moves.
"""
from __future__ import annotations

import math
from typing import Any, Final

from autopilot.core.events import NamedValue, Text
from autopilot.core.joystick import Arm, Disarm, GainChanged, Joystick, Notice
from autopilot.core.mission_items import MissionStore
from autopilot.core.parameters import ParameterStore
from autopilot.core.rc_override import RcOverride
from autopilot.core.vehicle import SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING, Vehicle
from autopilot.geodesy import HomeFrame
from autopilot.guidance.mission import MissionPlan, PlanSettings
from autopilot.guidance.modes import ModeGuidance, PilotInput
from autopilot.messages import Estimate, Mode

AUTO_YAW_SLEW_RATE_DPS: Final = 60.0      # ArduSub/config.h
POS_IGNORE, Z_IGNORE, YAW_IGNORE = 0x7, 0x4, 0x400


class GroundCommands:
    # the state these calls use, set by VehicleCore.__init__ (declared here for mypyc)
    pipeline: Any                  # autopilot/runtime.py's Pipeline (the core does not import it)
    vehicle: Vehicle
    guidance: ModeGuidance
    missions: MissionStore
    home: HomeFrame
    joystick: Joystick
    rc: RcOverride
    params: ParameterStore
    speed_override: float | None
    _pending: list
    _gain_reported: bool
    _mission_prev_t: float
    tick_t: float = 0.0            # the vehicle time of the last tick (the core sets it)
    _replan: bool = False

    def _plan_settings(self) -> PlanSettings:
        raise NotImplementedError          # VehicleCore's: the speeds and radii of a plan

    # ------------------------------------------------------------------ speed
    def change_speed(self, speed) -> bool:
        self.speed_override = speed
        if self.vehicle.mode == Mode.AUTO and self.guidance.mission is not None:
            self._replan = True
        return True

    def _replan_if_due(self, t: float, est: Estimate) -> None:
        """DO_CHANGE_SPEED in AUTO: the rest of the mission from here at the new speed."""
        if not self._replan:
            return
        self._replan = False
        g = self.guidance
        plan, mt = g.mission, g.mission_time(t)
        if self.vehicle.mode != Mode.AUTO or plan is None or mt is None or plan.ended(mt):
            return
        items = list(self.missions.items)
        current = plan.item_at(mt)
        rest = items[:1] + [it for it in items[1:] if it.seq >= current]
        if len(rest) < 2:
            return
        g.mission = MissionPlan(rest, self.home, est.state.eta, self._plan_settings())
        g.mission_t0 = t
        self._mission_prev_t = 0.0

    # ------------------------------------------------------------------ guided
    def guided_target(self, t: float, x, y, z, yaw, type_mask: int) -> None:
        """SET_POSITION_TARGET_*: fly to (x, y, z) NED (yaw unless masked) in GUIDED; in
        ALT_HOLD only z, the depth target (SET_POSITION_TARGET_GLOBAL_INT, as ArduSub)."""
        est = self.pipeline.estimate
        if est is None:
            return
        if self.vehicle.mode == Mode.ALT_HOLD and not type_mask & Z_IGNORE \
                and math.isfinite(z) and self.guidance.hold is not None:
            hx, hy, _, hpsi = self.guidance.hold
            self.guidance.hold = (hx, hy, max(0.0, z), hpsi)
            return
        if self.vehicle.mode != Mode.GUIDED:
            return
        if not all(math.isfinite(v) for v in (x, y, z)) or type_mask & POS_IGNORE == POS_IGNORE:
            self._pending.append(Text("Guided: position target ignored"))
            return
        psi = yaw if (type_mask & YAW_IGNORE) == 0 and math.isfinite(yaw) else float("nan")
        self.guidance.fly_to(t, est.state.eta, (x, y, max(0.0, z), psi))

    def reposition(self, lat: float, lon: float, alt: float):
        """MAV_CMD_DO_REPOSITION (the command protocol has checked the mode and flags): GUIDED
        to the location; ``alt`` m, negative under water, NaN the current depth."""
        est = self.pipeline.estimate
        if est is None or not est.position_valid:
            return (False, "Reposition: no position estimate")
        v = self.vehicle
        if v.mode != Mode.GUIDED:
            outcome = v.set_mode(Mode.GUIDED, self.tick_t)
            if not outcome.ok:
                return (False, outcome.reason)
        north, east, _ = self.home.to_ned(lat, lon)
        depth = -alt if math.isfinite(alt) else est.state.eta[2]
        self.guidance.fly_to(self.tick_t, est.state.eta, (north, east, max(0.0, depth),
                                                           float("nan")))
        return True

    def condition_yaw(self, angle_deg: float, rate_dps: float, direction: int, relative: bool):
        """MAV_CMD_CONDITION_YAW in GUIDED (parameters checked by the command protocol)."""
        if self.vehicle.mode != Mode.GUIDED:
            return (False, "Condition yaw: only in GUIDED")
        est = self.pipeline.estimate
        if est is None:
            return (False, "Condition yaw: no heading estimate")
        ref = self.pipeline.ref
        psi = ref.eta_d[3] if ref is not None and math.isfinite(ref.eta_d[3]) \
            else est.state.eta[3]
        rate = math.radians(rate_dps if rate_dps > 0 else AUTO_YAW_SLEW_RATE_DPS)
        direction = int(direction)
        if relative:
            direction = direction or 1
            goal = psi + direction * math.radians(angle_deg)
        else:
            goal = math.radians(angle_deg)
        self.guidance.yaw_to(self.tick_t, psi, goal, rate, direction)
        return True

    # ------------------------------------------------------------------ the pilot
    def manual_control(self, t: float, x, y, z, r, buttons: int) -> PilotInput:
        """One MANUAL_CONTROL (``buttons``: bits 0-15 of buttons, 16-31 of buttons2): the
        button functions carried out through the same checks as COMMAND_LONG arming and
        SET_MODE (refusals told in the same words), the sticks scaled by the pilot gain."""
        v = self.vehicle
        sticks, actions = self.joystick.manual_control(x, y, z, r, buttons, v.armed)
        if not self._gain_reported:                 # the GCS learns the gain at once
            self._gain_reported = True
            self._pending.append(NamedValue("PilotGain", self.joystick.gain, t))
        for act in actions:
            if isinstance(act, Arm):
                outcome, severity = v.arm(t), SEVERITY_CRITICAL
            elif isinstance(act, Disarm):
                outcome, severity = v.disarm(t), SEVERITY_WARNING
            elif isinstance(act, GainChanged):
                self._pending.append(NamedValue("PilotGain", act.gain, t))
                continue
            elif isinstance(act, Notice):
                self._pending.append(Text(act.text, SEVERITY_INFO))
                continue
            else:
                outcome, severity = v.set_mode(act.mode, t), SEVERITY_WARNING
            if not outcome.ok:
                self._pending.append(Text(outcome.reason, severity))
        self.rc.manual_control(t, sticks.x, sticks.y, sticks.z, sticks.r)
        return PilotInput(sticks.x, sticks.y, 0.0 - sticks.z, sticks.r, t)

    def rc_override(self, t: float, channels) -> None:
        """One RC_CHANNELS_OVERRIDE from SYSID_MYGCS (autopilot/core/rc_override.py)."""
        self.rc.rc_channels_override(t, channels)

    def _rc_timeout(self) -> float:
        return float(self.params.get("RC_OVERRIDE_TIME")) if "RC_OVERRIDE_TIME" in self.params \
            else 3.0
