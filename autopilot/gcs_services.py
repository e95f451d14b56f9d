"""Ground-station services: the vehicle's MAVLink surface wired to the vehicle, guidance and
parameters (part of the runtime layer: it knows the protocols and the stages, no socket).

Protocol timeouts run on the wall clock (a ground station is a wall-clock peer); telemetry
rates, pilot input and the mission on the vehicle's clock (the sensor time).
"""
from __future__ import annotations

import math
from pathlib import Path

from autopilot.control import load_gains, make_controller
from autopilot.geodesy import HomeFrame
from autopilot.guidance.mission import MissionPlan, PlanSettings
from autopilot.guidance.modes import GuidanceSettings, ModeGuidance, PilotInput
from autopilot.mavlink.commands import CommandHooks, CommandProtocol
from autopilot.core.mission_items import MissionStore
from autopilot.mavlink.mission import MissionProtocol
from autopilot.control.parameters import (CTRL_TYPES, apply_gains, controller_name,
                                          gains_from_parameters)
from autopilot.core.parameters import ParameterStore, build_parameters
from autopilot.mavlink.params import ParamProtocol
from autopilot.mavlink.telemetry import GcsHeartbeatMonitor, NavOutput, Snapshot, Telemetry
from autopilot.core.vehicle import Mode, Vehicle, VehicleSettings

CTRL_TYPE_VALUES = {name: i for i, name in enumerate(CTRL_TYPES)}    # "OSMC" -> 2
FRAME_CONFIGS = {"vectored6": 1, "direct4": 7}


class GcsServices:
    def __init__(self, mav, pipeline, settings, state_dir: Path | None = None):
        self.mav = mav
        self.pipeline = pipeline
        self.home = HomeFrame(settings.home_lat_deg, settings.home_lon_deg)
        self.home_lat_lon = (settings.home_lat_deg, settings.home_lon_deg)   # HOME_POSITION
        self.base_gains = load_gains(settings.gains)
        overrides = {"CTRL_TYPE": CTRL_TYPE_VALUES.get(settings.controller.upper(), 2),
                     "FRAME_CONFIG": FRAME_CONFIGS.get(settings.frame, 7)}
        persist = state_dir / f"params-{settings.gains}.json" if state_dir else None
        self.params = ParameterStore(build_parameters(self.base_gains, overrides=overrides),
                                     persist, on_change=self._param_changed)
        self.warnings = self.params.load_persisted() if persist else []
        self._apply_all_gains()
        # built once here (after load_persisted) and again by _param_changed on every write
        self.vehicle = Vehicle(VehicleSettings.from_params(self.params.get),
                               has_mission=self.has_mission)
        self.missions = MissionStore(self.home)
        # 10 re-requests per item (the spec leaves the count open): a lossy acoustic or tether
        # link at 20% loss each way still completes long uploads.
        self.mission = MissionProtocol(mav, self.missions, max_retries=10,
                                       on_new_mission=self._new_mission)
        self.telemetry = Telemetry(mav)
        hooks = CommandHooks(has_mission=self.has_mission, mission_start=self.mission_start,
                             set_mission_current=self._set_current, set_home=self._set_home,
                             change_speed=self._change_speed)
        self.commands = CommandProtocol(mav, self.vehicle, hooks, telemetry=self.telemetry)
        self.params_proto = ParamProtocol(mav, self.params)
        self.heartbeats = GcsHeartbeatMonitor()
        self.guidance = ModeGuidance(self._guidance_settings(), pipeline.reference)
        self.pilot = PilotInput()
        self.outbox: list = []
        self.speed_override: float | None = None
        self.mission_prev_t = 0.0
        self.nav = NavOutput()
        self._restart_mission = False
        self.motor_direction = self._motor_directions()

    # ------------------------------------------------------------------ parameters
    def _guidance_settings(self) -> GuidanceSettings:
        get = self.params.get
        return GuidanceSettings(speed_mps=get("WPNAV_SPEED") / 100.0,
                                accel_mps2=get("WPNAV_ACCEL") / 100.0,
                                climb_mps=get("WPNAV_SPEED_UP") / 100.0,
                                turn_radius_m=get("WP_RADIUS_M"))

    def plan_settings(self) -> PlanSettings:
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
        if name.startswith("WP"):
            self.guidance.s = self._guidance_settings()
        if name.startswith("MOT_"):
            self.motor_direction = self._motor_directions()

    # ------------------------------------------------------------------ mission hooks
    def has_mission(self) -> bool:
        return self.missions.count > 1 or self.pipeline.reference is not None

    def _new_mission(self, items: list) -> None:
        if self.vehicle.mode == Mode.AUTO and self.guidance.mission is not None:
            self.outbox += self.telemetry.statustext("New mission: restart AUTO to fly it")

    def start_mission(self, t: float, eta) -> None:
        """Build the plan from the held items at the current pose (AUTO entry, MISSION_START)."""
        items = list(self.missions.items)
        self.guidance.mission = (MissionPlan(items, self.home, eta, self.plan_settings())
                                 if len(items) > 1 else None)
        self.guidance.enter(Mode.AUTO, t, eta)
        self.mission_prev_t = 0.0
        if self.guidance.mission is not None:
            self.outbox += self.mission.set_current(self.guidance.mission.first_seq)

    def mission_start(self):
        self._restart_mission = True
        return True

    def _set_current(self, seq: int):
        if not self.mission.can_set_current(seq):
            return (False, f"no mission item {seq}")
        self.outbox += self.mission.set_current(seq)
        return True

    def _set_home(self, lat, lon, use_current: bool):
        est = self.pipeline.estimate
        if use_current:
            if est is None:
                return (False, "no position estimate")
            lat, lon, _ = self.home.to_geodetic(est.state.eta[0], est.state.eta[1])
        if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
            return (False, "home needs a latitude and longitude")
        self.home_lat_lon = (lat, lon)     # reported as HOME_POSITION; the NED origin stays
        return True

    def _change_speed(self, speed):
        self.speed_override = speed
        return True

    # ------------------------------------------------------------------ messages
    def handle(self, msg, wall_s: float, sim_s: float) -> list:
        kind = msg.get_type()
        out: list = []
        if kind == "HEARTBEAT":
            self.heartbeats.handle(msg, wall_s)
        elif kind.startswith("PARAM_"):
            out = self.params_proto.handle(msg, wall_s)
        elif kind.startswith("MISSION_"):
            out = self.mission.handle(msg, wall_s)
        elif kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            out = self.commands.handle(msg, wall_s)
        elif kind == "REQUEST_DATA_STREAM":
            out = self.telemetry.handle(msg, wall_s)
        elif kind == "MANUAL_CONTROL" and msg.target in (0, 1):
            self.pilot = PilotInput.from_manual_control(msg.x, msg.y, msg.z, msg.r, sim_s)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._guided_target(sim_s, msg.x, msg.y, msg.z, msg.yaw, msg.type_mask)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            north, east, _ = self.home.to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
            self._guided_target(sim_s, north, east, -msg.alt, msg.yaw, msg.type_mask)
        return out + self._drain()

    def _guided_target(self, t: float, x, y, z, yaw, type_mask: int) -> None:
        est = self.pipeline.estimate
        if self.vehicle.mode != Mode.GUIDED or est is None:
            return
        if not all(math.isfinite(v) for v in (x, y, z)) or type_mask & 0x7 == 0x7:
            self.outbox += self.telemetry.statustext("Guided: position target ignored")
            return
        psi = yaw if (type_mask & 0x400) == 0 and math.isfinite(yaw) else float("nan")
        self.guidance.fly_to(t, est.state.eta, (x, y, max(0.0, z), psi))

    def _drain(self) -> list:
        out, self.outbox = self.outbox, []
        return out

    def poll(self, wall_s: float) -> list:
        return self.params_proto.poll(wall_s) + self.mission.poll(wall_s) + self._drain()

    # ------------------------------------------------------------------ each control step
    def step_mode(self, t: float, wall_s: float, est) -> list:
        """Failsafes, mode changes and mission progress before the controller runs."""
        plan = self.guidance.mission
        mt = self.guidance.mission_time(t)
        out = []
        if self.vehicle.mode == Mode.AUTO and plan is not None and mt is not None:
            for seq in plan.reached(self.mission_prev_t, mt):   # before the end switches mode
                out += self.mission.reached(seq)
                nxt = plan.item_at(mt)
                if self.mission.can_set_current(nxt):
                    out += self.mission.set_current(nxt)
            self.mission_prev_t = mt
        ended = (self.vehicle.mode == Mode.AUTO and plan is not None and mt is not None
                 and plan.ended(mt))
        surface = plan.ends_at_surface if plan is not None else False
        events = self.vehicle.update(t, est, self.heartbeats.age(wall_s), ended, surface)
        for ev in events:
            out += self.telemetry.statustext(str(ev), getattr(ev, "severity", 4))
        self.sync_mode(t, est)
        return out + self._drain()

    def sync_mode(self, t: float, est) -> None:
        """A new mode (or MISSION_START) takes what it holds from the current pose."""
        mode = self.vehicle.mode
        if mode != self.guidance.mode or self._restart_mission:
            self._restart_mission = False
            self.pipeline.controller.reset()
            if mode == Mode.AUTO:
                self.start_mission(t, est.state.eta)
            else:
                self.guidance.enter(mode, t, est.state.eta)

    def telemetry_due(self, t: float, commands, saturated: bool, escs=None,
                      esc_healthy=None, esc_bus: str = "can", esc_timeout_s: float = 0.5) -> list:
        """``escs``: the output's ThrusterReports (None: no ESC feedback, HIL)."""
        est = self.pipeline.estimate
        lat, lon = self.home_lat_lon
        snap = Snapshot(time_s=t, estimate=est, vehicle=self.vehicle, commands=commands,
                        home_lat_deg=lat, home_lon_deg=lon,
                        current_ned=getattr(self.pipeline.controller, "current_estimate", None),
                        nav=self._nav(), mission_current=self.mission.mission_current,
                        motors_healthy=not saturated, escs=escs,
                        esc_healthy=esc_healthy if escs is not None else None,
                        esc_bus=esc_bus, esc_timeout_s=esc_timeout_s,
                        battery_voltage_v=_battery_voltage(escs))
        return self.telemetry.due(t, snap)

    def _nav(self) -> NavOutput:
        p = self.pipeline
        if p.ref is None or p.estimate is None:
            return self.nav
        (xd, yd, zd, psid), (x, y, z, _) = p.ref.eta_d, p.estimate.state.eta
        dn, de = xd - x, yd - y
        self.nav = NavOutput(nav_bearing_deg=math.degrees(psid) % 360.0,
                             target_bearing_deg=math.degrees(math.atan2(de, dn)) % 360.0,
                             wp_dist_m=math.hypot(dn, de), alt_error_m=z - zd,
                             xtrack_error_m=math.hypot(dn, de))
        return self.nav


def _battery_voltage(escs) -> float | None:
    """The supply voltage the ESCs measure (the highest: a silent ESC reports nothing)."""
    volts = [r.voltage_v for r in escs or () if r.last_seen_s is not None and r.voltage_v > 0]
    return max(volts) if volts else None
