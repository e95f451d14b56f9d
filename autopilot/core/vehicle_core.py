"""The vehicle core (docs/architecture.md): modes, failsafes, the mission held and flown,
guidance selection, thruster health, and the parameters bound to the pipeline. No pymavlink, no
I/O, no clock: time comes in with each call.

One call per control tick, ``step(t, estimate, reports, ground) -> CoreStep``: the setpoint the
pipeline flies this tick and the events for the operator, in the order they happened. Ground
stations act through the other methods (arm and modes on ``vehicle``, mission start, home,
speed, guided targets, parameter writes on ``params``); the MAVLink surface
(autopilot/mavlink/surface.py) decodes messages into those calls and encodes the events. This is
the only object that changes the pipeline (controller, gains, healthy thrusters).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from autopilot.control import load_gains, make_controller
from autopilot.control.parameters import (CTRL_TYPES, apply_gains, controller_name,
                                          gains_from_parameters)
from autopilot.core.events import CurrentItem, ItemReached, NamedValue, Text  # noqa: F401
from autopilot.core.ground_commands import GroundCommands
from autopilot.core.joystick import Joystick, JoystickSettings
from autopilot.core.mission_file import MISSION_FILE_NAME, MissionFile
from autopilot.core.mission_items import (
    MISSION_MODE_MISSION, MISSION_MODE_SUSPENDED, MISSION_MODE_UNKNOWN, MISSION_STATE_ACTIVE,
    MISSION_STATE_COMPLETE, MISSION_STATE_PAUSED, MissionStore)
from autopilot.core.motor_test import MotorTest
from autopilot.core.parameters import ParameterStore, build_parameters
from autopilot.core.rc_override import RcOverride
from autopilot.core.vehicle import (SEVERITY_WARNING, Vehicle,
                                    VehicleSettings)
from autopilot.geodesy import HomeFrame
from autopilot.guidance.mission import MissionPlan, PlanSettings
from autopilot.guidance.modes import Guidance, GuidanceSettings, ModeGuidance, PilotInput
from autopilot.messages import (DepthSample, EnclosureSample, Estimate, LeakSample, Mode,
                                PowerSample, RangeSample, Reference, ThrusterReport, Vec4)
from autopilot.scalars import isfinite, ssa
from autopilot.thruster_health import ThrusterHealth

CTRL_TYPE_VALUES: Final = {name: i for i, name in enumerate(CTRL_TYPES)}    # "OSMC" -> 2
FRAME_CONFIGS: Final = {"vectored6": 1, "direct4": 7}


# ---------------------------------------------------------------- what goes in and out
@dataclass(frozen=True)
class GroundInput:
    """What the ground stations hold at this tick: the pilot's sticks, the age (wall s) of
    the last GCS heartbeat (None: none heard, so no GCS failsafe) and the ground-station
    (wall) clock, for the motor test's keep-alive (None: no ground station)."""

    pilot: PilotInput = PilotInput()
    gcs_age_s: float | None = None
    wall_s: float | None = None


class Setpoint:
    """What the pipeline flies this tick. (Built every tick: plain classes here and in
    ``CoreStep``, whose compiled ``__init__`` is native; a dataclass's is generated Python.)"""

    def __init__(self, guidance: Guidance, thrust_allowed: bool,
                 motor_direction: tuple[float, ...], reset_faults: bool = False,
                 motor_test: tuple[float, ...] | None = None):
        self.guidance = guidance
        self.thrust_allowed = thrust_allowed
        self.motor_direction = motor_direction      # MOT_n_DIRECTION, applied at the output
        self.reset_faults = reset_faults            # disarmed: the output takes faulted ESCs back
        self.motor_test = motor_test                # DO_MOTOR_TEST: these commands, as they are

    def directed(self, commands) -> tuple[float, ...]:
        return tuple(d * c for d, c in zip(self.motor_direction, commands))

    def output_commands(self, commands) -> tuple[float, ...]:
        """What the output sends: the allocator's commands with MOT_n_DIRECTION, or during a
        motor test the test's commands (autopilot/core/motor_test.py)."""
        return self.motor_test if self.motor_test is not None else self.directed(commands)


class CoreStep:
    def __init__(self, setpoint: Setpoint, events: list | None = None):
        self.setpoint = setpoint
        self.events: list = [] if events is None else events    # Text | ItemReached | CurrentItem


# ---------------------------------------------------------------- the core
class VehicleCore(GroundCommands):
    def __init__(self, pipeline, settings, state_dir: Path | None = None,
                 status_timeout_s: float = 0.5):
        self.pipeline = pipeline
        self.home = HomeFrame(settings.home_lat_deg, settings.home_lon_deg)
        self.home_lat_lon = (settings.home_lat_deg, settings.home_lon_deg)   # HOME_POSITION
        self.base_gains = load_gains(settings.gains)
        self.params, self.warnings = _parameters(settings, self.base_gains, state_dir,
                                                 self._param_changed)
        self._apply_all_gains()
        self.vehicle = Vehicle(VehicleSettings.from_params(self.params.get),
                               has_mission=self.has_mission)
        self.missions = MissionStore(self.home)
        self.mission_file = (MissionFile(state_dir / MISSION_FILE_NAME)
                             if state_dir is not None else None)
        self._restore_mission()
        self.guidance = ModeGuidance(self._guidance_settings(), pipeline.reference)
        names = [t.name for t in pipeline.frame.thrusters]
        self.health = ThrusterHealth(len(names), status_timeout_s, names)
        self.motor_direction = self._motor_directions()
        self.joystick = Joystick(JoystickSettings.from_params(self.params.get))
        self._gain_reported = False
        self.rc = RcOverride(self._rc_timeout())     # MANUAL_CONTROL + RC_CHANNELS_OVERRIDE
        self.motor_test = MotorTest(len(names))
        self.speed_override: float | None = None
        self._replan = False                   # DO_CHANGE_SPEED mid-mission: fly on at it
        self.start_pending = settings.start_armed
        self._mission_prev_t = 0.0
        self._restart_mission = False
        self._was_armed = False
        self._pending: list = []               # events from calls between ticks
        self.power: PowerSample | None = None  # the power module's last sample (the runtime's)
        self.leak = False                      # the leak detector's last reading
        self.enclosure: EnclosureSample | None = None
        self.depth_sensor: DepthSample | None = None   # the external pressure sensor's last
        self.rangefinder: RangeSample | None = None    # the DVL's last range to the bottom
        self.sensor_states: dict[str, str] = {}   # sensor health at the last tick

    # ------------------------------------------------------------------ each control tick
    def step(self, t: float, est: Estimate, reports: list[ThrusterReport] | None,
             ground: GroundInput, sensors: dict | None = None) -> CoreStep:
        """Mission progress, failsafes and mode changes, the scripted start, thruster health,
        then the reference for this tick. ``sensors``: the sensor-health states
        (autopilot/estimation/sensor_health.py)."""
        events, self._pending = self._pending, []
        self.tick_t = t
        self.sensor_states = sensors or {}
        ended, surface = self._mission_progress(t, events)
        pilot = self.rc.pilot(t) if self.rc.used else ground.pilot
        pilot_t = pilot.time_s
        for ev in self.vehicle.update(t, est, ground.gcs_age_s, ended, surface, self.power,
                                      self.leak, self.enclosure,
                                      t - pilot_t if isfinite(pilot_t) else None,
                                      sensors, self._heading_error(est)):
            events.append(Text(str(ev), getattr(ev, "severity", SEVERITY_WARNING)))
        self._sync_mode(t, est, events)
        if self.start_pending:
            self._auto_start(t)
            self._sync_mode(t, est, events)
        self._mission_status()
        reset = self._thruster_health(t, reports, events)
        self._motor_test_tick(ground.wall_s, events)
        self._replan_if_due(t, est)
        guidance = self.guidance.guidance(t, est.state.eta, pilot)
        test = self.motor_test.commands
        setpoint = Setpoint(guidance, self.vehicle.thrust_allowed and test is None,
                            self.motor_direction, reset, test)
        return CoreStep(setpoint, events)

    def _motor_test_tick(self, wall_s: float | None, events: list) -> None:
        """The motor test's keep-alive (a timeout disarms, as ArduSub); disarmed, the input
        hold is cleared (ArduSub init_disarm_motors)."""
        for tx in self.motor_test.tick(wall_s, self.vehicle.armed):
            events.append(Text(tx.text, tx.severity))
            self.vehicle.disarm(wall_s if wall_s is not None else self.tick_t)
        if not self.vehicle.armed:
            self.joystick.clear_hold()

    def _heading_error(self, est: Estimate) -> float | None:
        """The last tick's reference heading less the estimate's (rad; the crash check)."""
        ref = self.pipeline.ref
        if ref is None or not isfinite(ref.eta_d[3]):
            return None
        return ssa(ref.eta_d[3] - est.state.eta[3])

    def _mission_progress(self, t: float, events: list) -> tuple[bool, bool]:
        """Items reached and the NAV item now flown; (mission ended, it ends at the surface).
        At the end the mission is COMPLETE and its current item the last (MAVSDK's mission_raw
        ignores a MISSION_CURRENT naming the item last reached, so its progress stays whole)."""
        plan = self.guidance.mission
        mt = self.guidance.mission_time(t)
        if plan is None:
            return False, False
        if self.vehicle.mode != Mode.AUTO or mt is None:
            return False, plan.ends_at_surface
        ended = plan.ended(mt)
        reached = plan.reached(self._mission_prev_t, mt)    # before the end switches mode
        for seq in reached:
            if 0 <= seq < self.missions.count:
                events.append(ItemReached(seq))
        self._mission_prev_t = mt
        if ended and self.missions.state != MISSION_STATE_COMPLETE:
            self.missions.state = MISSION_STATE_COMPLETE
            self._set_current(self.missions.count - 1, events)
        elif reached and not ended:
            self._set_current(self.missions.nav_seq(plan.item_at(mt)), events)
        return ended, plan.ends_at_surface

    def _set_current(self, seq: int, events: list) -> bool:
        if not self.missions.set_current(seq):
            return False
        events.append(CurrentItem(seq))
        return True

    def _mission_status(self) -> None:
        """MISSION_CURRENT's mission_state and mission_mode (the store's): ACTIVE while AUTO
        flies the plan, PAUSED (mode 2, suspended) once AUTO is left mid-mission, COMPLETE after
        the last item; mission_mode 1 in AUTO. NO_MISSION / NOT_STARTED are the store's own."""
        m = self.missions
        auto = self.vehicle.mode == Mode.AUTO
        if m.count <= 1:
            m.state = None
        elif m.state == MISSION_STATE_ACTIVE and not auto:
            m.state = MISSION_STATE_PAUSED
        m.mission_mode = (MISSION_MODE_MISSION if auto else MISSION_MODE_SUSPENDED
                          if m.state == MISSION_STATE_PAUSED else MISSION_MODE_UNKNOWN)

    def _sync_mode(self, t: float, est: Estimate, events: list) -> None:
        """A new mode (or MISSION_START) takes what it holds from the current pose."""
        mode = self.vehicle.mode
        if mode != self.guidance.mode or self._restart_mission:
            self._restart_mission = False
            self.pipeline.controller.reset()
            if mode == Mode.AUTO:
                self._start_mission(t, est.state.eta, events)
            else:
                self.guidance.enter(mode, t, est.state.eta)

    def _start_mission(self, t: float, eta, events: list) -> None:
        """Build the plan from the held items at the current pose (AUTO entry, MISSION_START)."""
        items = list(self.missions.items)
        self.guidance.mission = (MissionPlan(items, self.home, eta, self._plan_settings())
                                 if len(items) > 1 else None)
        self.guidance.enter(Mode.AUTO, t, eta)
        self._mission_prev_t = 0.0
        self.missions.state = MISSION_STATE_ACTIVE if self.guidance.mission is not None else None
        if self.guidance.mission is not None:
            self._set_current(self.missions.nav_seq(self.guidance.mission.first_seq), events)

    def _auto_start(self, t: float) -> None:
        """Scripted scenarios: AUTO and armed once the estimator has what AUTO needs."""
        v = self.vehicle
        if v.set_mode(Mode.AUTO, t)[0] and v.arm(t)[0]:
            self.start_pending = False

    def _thruster_health(self, t: float, reports, events: list) -> bool:
        """Allocate over the thrusters that remain when one goes silent or faults (and back
        when it returns). True when the output should take faulted ESCs back (disarmed)."""
        armed = self.vehicle.armed
        reset = self._was_armed and not armed
        if reset:
            self.health.reset()
        self._was_armed = armed
        for ev in self.health.update(t, reports):
            events.append(Text(ev.text, ev.severity, logged=True))
        allocator = self.pipeline.allocator
        if self.health.healthy != allocator.healthy:
            allocator.set_healthy(self.health.healthy)
            names = self.health.names
            self.vehicle.thrusters_out = ", ".join(
                f"{i + 1} ({names[i]}) {state}" for i, state in enumerate(self.health.states)
                if state != "ok")
        return reset

    def board_sample(self, sample: PowerSample | LeakSample | EnclosureSample | DepthSample
                     | RangeSample) -> None:
        """The sensor board's power module and leak detector, for the next tick's failsafes;
        the depth sensor's and rangefinder's last readings, for telemetry."""
        if isinstance(sample, LeakSample):
            self.leak = bool(sample.wet)
        elif isinstance(sample, DepthSample):
            self.depth_sensor = sample         # SCALED_PRESSURE2
        elif isinstance(sample, RangeSample):
            self.rangefinder = sample          # DISTANCE_SENSOR, RANGEFINDER
        elif isinstance(sample, EnclosureSample):
            self.enclosure = sample
        else:
            self.power = sample

    def sensor_link(self, t: float, up: bool) -> list:
        """The runtime's word on the sensor link (silent or lost, then ticking again): the
        sensor-loss failsafe (autopilot/core/vehicle.py). A scripted start does not survive a
        loss: the vehicle never arms or resumes a mission by itself afterwards."""
        if up:
            evs = self.vehicle.sensors_back(t)
        else:
            evs = self.vehicle.sensors_lost(t)
            self.start_pending = self.start_pending and not evs
        return [Text(str(ev), ev.severity, logged=True) for ev in evs]

    # ------------------------------------------------------------------ ground-station calls
    def has_mission(self) -> bool:
        return self.missions.count > 1 or self.pipeline.reference is not None

    def mission_replaced(self, _items: list) -> None:
        if self.vehicle.mode == Mode.AUTO and self.guidance.mission is not None:
            self._pending.append(Text("New mission: restart AUTO to fly it"))
        else:
            self.missions.state = None          # NOT_STARTED (NO_MISSION when cleared)

    def _restore_mission(self) -> None:
        """The mission and home the last run saved (a restart comes back disarmed with them)."""
        if self.mission_file is None:
            return
        saved, warnings = self.mission_file.load()
        self.warnings += warnings
        if saved.home_lat_lon is not None:
            self.home_lat_lon = saved.home_lat_lon
        self.missions.replace(saved.items)
        self.missions.on_save = self._save_mission

    def state_problem(self, text: str) -> None:
        """Something restored from ``--state`` could not be kept: logged at start and told to
        the ground station."""
        self.warnings.append(text)
        self._pending.append(Text(text, SEVERITY_WARNING))

    def _save_mission(self, items, home_lat_lon=None) -> None:
        """OSError propagates: the caller refuses what could not be kept."""
        if self.mission_file is not None:          # on_save is set only with a mission file
            self.mission_file.save(items, home_lat_lon or self.home_lat_lon)

    def mission_start(self) -> bool:
        self._restart_mission = True
        return True

    def set_home(self, lat, lon, use_current: bool):
        est = self.pipeline.estimate
        if use_current:
            if est is None:
                return (False, "no position estimate")
            lat, lon, _ = self.home.to_geodetic(est.state.eta[0], est.state.eta[1])
        if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
            return (False, "home needs a latitude and longitude")
        if self.mission_file is not None:
            try:
                self._save_mission(self.missions.items, (lat, lon))
            except OSError as exc:
                return (False, f"home not saved: {exc.strerror or exc}")
        self.home_lat_lon = (lat, lon)     # reported as HOME_POSITION; the NED origin stays
        return True

    def do_motor_test(self, wall_s: float, motor, throttle_type, throttle, order) -> bool:
        """MAV_CMD_DO_MOTOR_TEST (autopilot/core/motor_test.py): accepted or not, the texts
        queued as events."""
        ok, texts = self.motor_test.request(wall_s, self.vehicle.armed, motor, throttle_type,
                                            throttle, order)
        self._pending += [Text(tx.text, tx.severity) for tx in texts]
        return ok

    def take_events(self) -> list:
        """Events from ground-station calls since the last tick (sent without waiting for it)."""
        out, self._pending = self._pending, []
        return out

    # ------------------------------------------------------------------ state for telemetry
    @property
    def estimate(self) -> Estimate | None:
        return self.pipeline.estimate

    @property
    def reference(self) -> Reference | None:
        return self.pipeline.ref

    @property
    def current_estimate(self) -> Vec4 | None:
        """The observer's current estimate (NED m/s), None for controllers without one."""
        return getattr(self.pipeline.controller, "current_estimate", None)

    # ------------------------------------------------------------------ parameters
    def _guidance_settings(self) -> GuidanceSettings:
        get = self.params.get
        return GuidanceSettings(speed_mps=get("WPNAV_SPEED") / 100.0,
                                accel_mps2=get("WPNAV_ACCEL") / 100.0,
                                climb_mps=get("WPNAV_SPEED_UP") / 100.0,
                                turn_radius_m=get("WP_RADIUS_M"),
                                pilot_timeout_s=get("FS_PILOT_TIMEOUT"))

    def _plan_settings(self) -> PlanSettings:
        g = self._guidance_settings()
        return PlanSettings(self.speed_override or g.speed_mps, g.turn_radius_m,
                            min(g.climb_mps, self.params.get("WPNAV_SPEED_DN") / 100.0),
                            g.accel_mps2)

    def _apply_all_gains(self) -> None:
        p = self.pipeline
        name = controller_name(self.params)
        gains = gains_from_parameters(self.params, self.base_gains)
        if p.controller.name != name:
            p.controller = make_controller(name, p.vehicle_params, gains)
        apply_gains(p.controller, gains)

    def _motor_directions(self) -> tuple[float, ...]:
        """MOT_n_DIRECTION per thruster (n from 1); a thruster beyond those that
        config/autopilot.yaml declares (ArduSub's eight) keeps +1."""
        n = len(self.pipeline.frame.thrusters)
        names = (f"MOT_{i + 1}_DIRECTION" for i in range(n))
        return tuple(float(self.params.get(m)) if m in self.params else 1.0 for m in names)

    def _param_changed(self, name: str, _value: float) -> None:
        self.vehicle.settings = VehicleSettings.from_params(self.params.get)
        self._apply_all_gains()
        if name.startswith(("WP", "FS_PILOT")):
            self.guidance.s = self._guidance_settings()
        if name.startswith("MOT_"):
            self.motor_direction = self._motor_directions()
        if name == "RC_OVERRIDE_TIME":
            self.rc.timeout_s = self._rc_timeout()
        if name.startswith(("BTN", "JS_")):
            self.joystick.settings = JoystickSettings.from_params(self.params.get)


def _parameters(settings, gains, state_dir: Path | None,
                on_change) -> tuple[ParameterStore, list]:
    """The parameter table for this vehicle (CTRL_TYPE and FRAME_CONFIG from its settings),
    with the values persisted in ``state_dir`` restored; and the warnings that restoring gave."""
    overrides = {"CTRL_TYPE": CTRL_TYPE_VALUES.get(settings.controller.upper(), 2),
                 "FRAME_CONFIG": FRAME_CONFIGS.get(settings.frame, 7)}
    persist = state_dir / f"params-{settings.gains}.json" if state_dir else None
    store = ParameterStore(build_parameters(gains, overrides=overrides),
                           persist, on_change=on_change)
    return store, (store.load_persisted() if persist else [])
