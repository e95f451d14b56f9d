"""The vehicle state machine: arming, modes, failsafes (DESIGN 3, 4). Pure: no I/O, no clock.

ArduSub is the reference for every behaviour a ground station can see:

- custom mode numbers: ArduSub/mode.h ``Mode::Number`` (STABILIZE 0, ALT_HOLD 2, AUTO 3,
  GUIDED 4, SURFACE 9, POSHOLD 16, MANUAL 19);
- HEARTBEAT ``base_mode``/``system_status``: ArduSub/GCS_MAVLink_Sub.cpp ``base_mode()`` and
  ``vehicle_system_status()`` (STABILIZE_ENABLED | MANUAL_INPUT_ENABLED | CUSTOM_MODE_ENABLED
  always, GUIDED_ENABLED in AUTO/GUIDED/POSHOLD, SAFETY_ARMED when armed, never AUTO_ENABLED;
  CRITICAL while any failsafe is active, else ACTIVE armed, STANDBY disarmed);
- sensor loss: ArduSub/failsafe.cpp ``mainloop_failsafe_check`` (no main-loop tick for 2 s:
  motors to minimum, then disarm; cleared when the loop runs again, the vehicle staying
  disarmed). Here the loop runs on the sensor ticks, so a silent or lost sensor link is that
  failsafe: thrust is zeroed at the output at once, the core disarms and cancels a scripted
  start, and when sensing returns it stays disarmed until the pilot arms again (no mission
  resumes by itself);
- GCS failsafe: ArduSub/failsafe.cpp ``failsafe_gcs_check`` with FS_GCS_ENABLE 0 disabled,
  1 warn only, 2 disarm, 3 depth hold ("depth hold or position hold if available",
  ArduSub/defines.h: here POSHOLD when the position is valid, else ALT_HOLD), 4 surface; it
  never fires if no GCS was ever heard, acts once per loss and only when armed, warns every
  30 s, and disarms if the failsafe mode cannot be entered;
- modes that need a position (``requires_GPS()``: AUTO, GUIDED, POSHOLD) refuse to start
  without one (ArduSub/mode_poshold.cpp ``init``) and, once the position is lost, fall back to
  ALT_HOLD (ArduCopter's FS_EKF_ACTION "AltHold": ArduSub's POSHOLD keeps depth control and
  hands horizontal control to the pilot when ``!position_ok()``, which is what ALT_HOLD is).
  SURFACE only needs depth here (ArduSub marks it requires_GPS, but surfacing is the last
  failsafe and must stay available without a position);
- sensor health, EKF (FS_EKF_ACTION, FS_EKF_THRESH) and crash check (FS_CRASH_CHECK):
  autopilot/core/nav_failsafes.py;
- arming: ArduPilot AP_Arming; reasons read "Arm: ..."; ``force`` (MAV_CMD_COMPONENT_ARM_DISARM
  param2 = 21196) skips the checks as ArduPilot does; disarming is always allowed (ArduSub).

Disarmed means zero thrust: the runtime sends zero commands whenever ``thrust_allowed`` is
False.
"""
from __future__ import annotations

from typing import Callable, Final

from autopilot.core.battery import FS_BATT_DISARM, FS_BATT_SURFACE, BatteryMonitor
from autopilot.core.battery import text as battery_text
from autopilot.core.enclosure import OverLimit
from autopilot.core.nav_failsafes import DISARM, MANUAL, CrashCheck, EkfCheck, SensorFailsafes
from autopilot.core.vehicle_settings import (  # noqa: F401  (re-exported: the FS_* values)
    FS_GCS_DISABLED, FS_GCS_DISARM, FS_GCS_HOLD, FS_GCS_SURFACE, FS_GCS_WARN_ONLY,
    FS_LEAK_DISABLED, FS_LEAK_SURFACE, FS_LEAK_WARN_ONLY, FS_PILOT_INPUT_DISABLED,
    FS_PILOT_INPUT_DISARM, FS_PILOT_INPUT_WARN_ONLY, GCS_WARN_PERIOD_S, LEAK_WARN_PERIOD_S,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_STABILIZE_ENABLED, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL, MAV_STATE_STANDBY,
    SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_NOTICE, SEVERITY_WARNING, VehicleSettings)
from autopilot.core.events import Event, Outcome  # noqa: F401  (re-exported)
from autopilot.messages import EnclosureSample, Estimate, Mode, PowerSample


NEEDS_POSITION: Final = frozenset((Mode.AUTO, Mode.GUIDED, Mode.POSHOLD))
POSITION_CONTROL: Final = NEEDS_POSITION
DEPTH_CONTROL: Final = frozenset((Mode.ALT_HOLD, Mode.SURFACE, Mode.POSHOLD, Mode.AUTO,
                                   Mode.GUIDED))


class Vehicle:
    """Armed state, mode and failsafes. Feed it ``update`` every control step; ask it
    ``arm``/``disarm``/``set_mode`` on commands."""

    def __init__(self, settings: VehicleSettings | Callable[[], VehicleSettings] | None = None,
                 has_mission: Callable[[], bool] | None = None, mode: Mode = Mode.MANUAL):
        self._settings = settings if settings is not None else VehicleSettings()
        self.has_mission = has_mission
        self.armed = False
        self.mode = Mode(mode)
        self.estimate: Estimate | None = None
        self.failsafe_gcs = False
        self.failsafe_position = False
        self.failsafe_depth = False
        self.failsafe_sensors = False
        self.battery = BatteryMonitor()
        self.failsafe_leak = False
        self._leak_warned_s: float | None = None
        self.internal_temperature = OverLimit("Internal temperature critical!")
        self.failsafe_pilot = False
        self.internal_pressure = OverLimit("Internal pressure critical!")
        self._gcs_warned_s: float | None = None
        self._gcs_lost = False
        self.sensor_failsafes = SensorFailsafes()     # autopilot/core/nav_failsafes.py
        self.ekf_check = EkfCheck()
        self.crash_check = CrashCheck()
        self.thrusters_out = ""        # e.g. "1 (front_right) silent": set by the ESC monitor

    # ------------------------------------------------------------------ settings, state
    @property
    def settings(self) -> VehicleSettings:
        s = self._settings
        return s if isinstance(s, VehicleSettings) else s()

    @settings.setter
    def settings(self, value: VehicleSettings | Callable[[], VehicleSettings]) -> None:
        self._settings = value

    @property
    def thrust_allowed(self) -> bool:
        return self.armed

    @property
    def failsafes(self) -> frozenset:
        return frozenset(name for name, on in (("gcs", self.failsafe_gcs),
                                              ("position", self.failsafe_position),
                                              ("depth", self.failsafe_depth),
                                              ("sensors", self.failsafe_sensors),
                                              ("battery", self.battery.level > 0),
                                              ("leak", self.failsafe_leak),
                                              ("pilot", self.failsafe_pilot),
                                              ("temperature", self.internal_temperature.active),
                                              ("pressure", self.internal_pressure.active),
                                              ("imu", "imu" in self.sensor_failsafes.bad),
                                              ("depth_sensor",
                                               "depth" in self.sensor_failsafes.bad),
                                              ("ekf", self.ekf_check.active),
                                              ("crash", self.crash_check.active))
                         if on)

    @property
    def custom_mode(self) -> int:
        return int(self.mode)

    @property
    def base_mode(self) -> int:
        flags = (MAV_MODE_FLAG_STABILIZE_ENABLED | MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                 | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if self.mode in POSITION_CONTROL:
            flags |= MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            flags |= MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    @property
    def system_status(self) -> int:
        if self.failsafes:
            return MAV_STATE_CRITICAL
        return MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY

    def _position_ok(self) -> bool:
        e = self.estimate
        return e is not None and bool(e.position_valid)

    def _mission_ok(self) -> bool:
        return bool(self.has_mission()) if self.has_mission is not None else False

    # ------------------------------------------------------------------ checks
    def mode_check(self, mode: int) -> Outcome:
        """Can ``mode`` be entered now? (the mode's ``init`` checks)."""
        try:
            m = Mode(int(mode))
        except ValueError:
            return Outcome(False, f"Mode {int(mode)} not available", "invalid")
        name = m.name
        if m in DEPTH_CONTROL and (self.estimate is None or "depth" in self.sensor_failsafes.bad):
            return Outcome(False, f"Mode change to {name} failed: requires depth", "temporary")
        if m in NEEDS_POSITION and not self._position_ok():
            return Outcome(False, f"Mode change to {name} failed: requires position",
                           "temporary")
        if m is Mode.AUTO and not self._mission_ok():
            return Outcome(False, "Mode change to AUTO failed: no mission", "failed")
        return Outcome(True)

    def arming_checks(self, mode: int | None = None) -> Outcome:
        """The pre-arm checks for ``mode`` (default: the current mode)."""
        m = self.mode if mode is None else Mode(int(mode))
        if self.estimate is None:
            return Outcome(False, "Arm: Waiting for state estimate", "temporary")
        bad = self.sensor_failsafes.bad
        if "imu" in bad:
            return Outcome(False, f"Arm: IMU {bad['imu']}", "temporary")
        if m in DEPTH_CONTROL and "depth" in bad:
            return Outcome(False, f"Arm: Depth sensor {bad['depth']}", "temporary")
        if m in NEEDS_POSITION and not self._position_ok():
            return Outcome(False, f"Arm: {m.name} needs a position estimate", "temporary")
        if m is Mode.AUTO and not self._mission_ok():
            return Outcome(False, "Arm: AUTO needs a mission", "failed")
        if self.thrusters_out:
            return Outcome(False, f"Arm: thruster {self.thrusters_out}"[:50], "temporary")
        return Outcome(True)

    # ------------------------------------------------------------------ commands
    def arm(self, now_s: float, force: bool = False) -> Outcome:
        if self.armed:
            return Outcome(True, "Already armed")
        if not force:
            check = self.arming_checks()
            if not check.ok:
                return check
        self.armed = True
        return Outcome(True, "Arming checks skipped (forced)" if force else "")

    def disarm(self, now_s: float) -> Outcome:
        self.armed = False
        return Outcome(True)

    def set_mode(self, mode: int, now_s: float) -> Outcome:
        check = self.mode_check(mode)
        if not check.ok:
            return check
        m = Mode(int(mode))
        self.mode = m
        return Outcome(True)

    def sensors_lost(self, now_s: float) -> list[Event]:
        """The sensor link went down or silent (no tick runs): disarm, once per loss."""
        if self.failsafe_sensors:
            return []
        self.failsafe_sensors = True
        was_armed = self.armed
        self.disarm(now_s)
        text = "Sensor data lost: disarmed" if was_armed else "Sensor data lost"
        return [Event(text, SEVERITY_CRITICAL)]

    def sensors_back(self, now_s: float) -> list[Event]:
        """Ticks again: the failsafe clears; the vehicle stays disarmed until the pilot arms."""
        if not self.failsafe_sensors:
            return []
        self.failsafe_sensors = False
        return [Event("Sensor data back: disarmed until armed", SEVERITY_NOTICE)]

    def _failsafe_mode(self, mode: Mode, now_s: float) -> bool:
        """Enter a failsafe mode; ArduSub disarms when that is impossible."""
        if self.set_mode(mode, now_s).ok:
            return True
        self.disarm(now_s)
        return False

    # ------------------------------------------------------------------ the step
    def update(self, now_s: float, estimate: Estimate | None,
               gcs_heartbeat_age_s: float | None, mission_ended: bool = False,
               surface_at_end: bool = False, power: PowerSample | None = None,
               leak: bool = False, enclosure: EnclosureSample | None = None,
               pilot_age_s: float | None = None, sensors: dict | None = None,
               heading_error_rad: float | None = None) -> list[Event]:
        """One step: record the estimate, run the failsafes, return the events to report.

        ``gcs_heartbeat_age_s``: seconds since the last GCS HEARTBEAT, None if none was ever
        received. ``mission_ended``: the mission has completed its last item (level, not
        edge: it acts while the mode is AUTO); ``surface_at_end``: the last item asks for the
        surface (NAV_RETURN_TO_LAUNCH / NAV_LAND), else the vehicle holds position."""
        self.estimate = estimate
        events: list[Event] = []
        self._mission_end(now_s, mission_ended, surface_at_end, events)
        self._position_check(now_s, events)
        self._depth_check(now_s, events)
        self._gcs_check(now_s, gcs_heartbeat_age_s, events)
        self._battery_check(now_s, power, events)
        self._leak_check(now_s, leak, events)
        self._enclosure_check(now_s, enclosure, events)
        self._pilot_check(now_s, pilot_age_s, events)
        self._nav_checks(now_s, sensors, heading_error_rad, events)
        return events

    def _nav_checks(self, now_s, sensors, heading_error_rad, events) -> None:
        """Sensor health, EKF, crash check (autopilot/core/nav_failsafes.py). ``sensors``:
        the sensor-health states (None: not screened); ``heading_error_rad``: the reference
        heading less the estimate's (None: no reference)."""
        s = self.settings
        for text, severity, action in self.sensor_failsafes.update(sensors or {}, self.armed):
            events.append(Event(text, severity))
            if action == DISARM:
                self.disarm(now_s)
            elif action == MANUAL and self.mode in DEPTH_CONTROL:
                self.set_mode(Mode.MANUAL, now_s)
        texts, disarm = self.ekf_check.check(now_s, self.estimate, s.fs_ekf_action,
                                             s.fs_ekf_thresh)
        texts2, disarm2 = self.crash_check.check(now_s, heading_error_rad, self.armed,
                                                 self.mode is Mode.MANUAL, s.fs_crash_check)
        events.extend(Event(t, SEVERITY_WARNING) for t in texts + texts2)
        if disarm or disarm2:
            self.disarm(now_s)

    def _pilot_check(self, now_s, age, events) -> None:
        """ArduSub failsafe_pilot_input_check: no MANUAL_CONTROL for FS_PILOT_TIMEOUT: "Lost
        manual control" CRITICAL once, sticks neutral (guidance centres them after the same
        timeout), disarm if FS_PILOT_INPUT is 2; new input clears it. ``age`` None (no input
        ever): no failsafe, as the GCS failsafe does not fire on a GCS never heard."""
        s = self.settings
        if s.fs_pilot_input == FS_PILOT_INPUT_DISABLED or age is None \
                or age < s.fs_pilot_timeout_s:
            self.failsafe_pilot = False
            return
        if self.failsafe_pilot:
            return
        self.failsafe_pilot = True
        events.append(Event("Lost manual control", SEVERITY_CRITICAL))
        if s.fs_pilot_input == FS_PILOT_INPUT_DISARM:
            self.disarm(now_s)

    def _enclosure_check(self, now_s, sample, events) -> None:
        """FS_TEMP_* / FS_PRESS_* (autopilot/core/enclosure.py): warn only, as ArduSub."""
        s = self.settings
        temp = sample.temperature_c if sample is not None else None
        press = sample.pressure_pa if sample is not None else None
        for check, value, limit, on in (
                (self.internal_temperature, temp, s.fs_temp_max_c, s.fs_temp_enable == 1),
                (self.internal_pressure, press, s.fs_press_max_pa, s.fs_press_enable == 1)):
            text = check.update(now_s, value, limit, on)
            if text:
                events.append(Event(text, SEVERITY_WARNING))

    def _leak_check(self, now_s, wet, events) -> None:
        """ArduSub failsafe_leak_check: dry (or FS_LEAK_ENABLE 0) clears; wet: "Leak Detected"
        CRITICAL every 20 s, and once per leak SURFACE if FS_LEAK_ENABLE is 2 and armed."""
        enable = self.settings.fs_leak_enable
        if not wet or enable == FS_LEAK_DISABLED:
            self.failsafe_leak = False
            return
        w = self._leak_warned_s
        if w is None or now_s < w or now_s - w >= LEAK_WARN_PERIOD_S:
            self._leak_warned_s = now_s
            events.append(Event("Leak Detected", SEVERITY_CRITICAL))
        if self.failsafe_leak:
            return
        self.failsafe_leak = True
        if enable == FS_LEAK_SURFACE and self.armed:
            self.set_mode(Mode.SURFACE, now_s)

    def _battery_check(self, now_s, sample, events) -> None:
        """BATT_* (autopilot/core/battery.py): a rising level is reported, then its action."""
        s = self.settings.battery
        level = self.battery.update(now_s, sample, self.armed, s)
        if level is None:
            return
        events.append(Event(battery_text(level, sample), SEVERITY_CRITICAL))
        action = s.crt_action if level == 2 else s.low_action
        if action == FS_BATT_DISARM:
            self.disarm(now_s)
        elif action == FS_BATT_SURFACE:
            self.set_mode(Mode.SURFACE, now_s)

    def _hold_mode(self) -> Mode:
        return Mode.POSHOLD if self._position_ok() else Mode.ALT_HOLD

    def _mission_end(self, now_s, ended, surface, events) -> None:
        if not ended or self.mode is not Mode.AUTO:
            return
        target = Mode.SURFACE if surface else self._hold_mode()
        if self._failsafe_mode(target, now_s):
            events.append(Event(f"Mission complete: {target.name}", SEVERITY_INFO))
        else:
            events.append(Event(f"Mission complete: {target.name} failed, disarmed",
                                SEVERITY_CRITICAL))

    def _position_check(self, now_s, events) -> None:
        if self._position_ok():
            if self.failsafe_position:
                self.failsafe_position = False
                events.append(Event("Position estimate regained", SEVERITY_INFO))
            return
        if not self.armed or self.mode not in NEEDS_POSITION:
            return
        self.failsafe_position = True
        if self._failsafe_mode(Mode.ALT_HOLD, now_s):
            events.append(Event("Position estimate lost: ALT_HOLD", SEVERITY_CRITICAL))
        else:
            events.append(Event("Position estimate lost: no depth, disarmed", SEVERITY_CRITICAL))

    def _depth_check(self, now_s, events) -> None:
        limit = self.settings.depth_max_m
        e = self.estimate
        depth = e.state.eta[2] if e is not None else float("nan")
        if not (limit > 0.0) or not (depth > limit):       # also clears on NaN / no estimate
            self.failsafe_depth = False
            return
        if self.failsafe_depth or not self.armed:
            return
        self.failsafe_depth = True
        if self._failsafe_mode(Mode.SURFACE, now_s):
            events.append(Event(f"Depth limit {limit:.1f} m exceeded: SURFACE", SEVERITY_CRITICAL))
        else:
            events.append(Event(f"Depth limit {limit:.1f} m exceeded: disarmed",
                                SEVERITY_CRITICAL))

    def _gcs_check(self, now_s, age, events) -> None:
        s = self.settings
        if s.fs_gcs_enable == FS_GCS_DISABLED or age is None:
            # disabled, or never heard a GCS: ArduSub does not failsafe on a GCS it never saw
            if self.failsafe_gcs or self._gcs_lost:
                self.failsafe_gcs = self._gcs_lost = False
            return
        if age < s.fs_gcs_timeout_s:
            if self._gcs_lost:
                events.append(Event("GCS heartbeat regained", SEVERITY_INFO))
            self.failsafe_gcs = self._gcs_lost = False
            self._gcs_warned_s = None
            return
        self._gcs_lost = True
        if (self._gcs_warned_s is None or now_s < self._gcs_warned_s
                or now_s - self._gcs_warned_s >= GCS_WARN_PERIOD_S):
            self._gcs_warned_s = now_s
            if self.failsafe_gcs or not self.armed or s.fs_gcs_enable == FS_GCS_WARN_ONLY:
                events.append(Event("GCS heartbeat lost", SEVERITY_WARNING))
        if self.failsafe_gcs or not self.armed:
            return
        self.failsafe_gcs = True
        action = s.fs_gcs_enable
        if action == FS_GCS_DISARM:
            self.disarm(now_s)
            events.append(Event("GCS heartbeat lost: disarmed", SEVERITY_CRITICAL))
        elif action == FS_GCS_HOLD:
            target = self._hold_mode()
            if self._failsafe_mode(target, now_s):
                events.append(Event(f"GCS heartbeat lost: {target.name}", SEVERITY_CRITICAL))
            else:
                events.append(Event("GCS heartbeat lost: hold failed, disarmed",
                                    SEVERITY_CRITICAL))
        elif action == FS_GCS_SURFACE:
            if self._failsafe_mode(Mode.SURFACE, now_s):
                events.append(Event("GCS heartbeat lost: SURFACE", SEVERITY_CRITICAL))
            else:
                events.append(Event("GCS heartbeat lost: surface failed, disarmed",
                                    SEVERITY_CRITICAL))
