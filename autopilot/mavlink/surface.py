"""The vehicle's MAVLink surface (docs/architecture.md): ground-station messages decoded into
vehicle-core calls, and the core's state and events encoded as telemetry. No socket (the runtime
sends what this returns through autopilot/mavlink/gcs_link.py) and no pipeline stage: everything
it reports it reads from the core.

Protocol timeouts run on the wall clock (a ground station is a wall-clock peer); telemetry
rates, pilot input and the mission on the vehicle's clock (the sensor time).
"""
from __future__ import annotations

import dataclasses
import math

from autopilot.core.battery import remaining_pct
from autopilot.core.rc_override import UINT16_MAX
from autopilot.core.vehicle import SEVERITY_INFO
from autopilot.core.vehicle_core import (CurrentItem, GroundInput, ItemReached, NamedValue, Text,
                                         VehicleCore)
from autopilot.guidance.modes import PilotInput
from autopilot.mavlink.commands import CommandHooks, CommandProtocol
from autopilot.mavlink.ftp import FtpService
from autopilot.mavlink.gcs_filter import GcsFilter
from autopilot.mavlink.gcs_link import addressed_to
from autopilot.mavlink.mission import MissionProtocol
from autopilot.mavlink.params import ParamProtocol
from autopilot.mavlink.telemetry import (HEARTBEAT, SYS_STATUS, GcsHeartbeatMonitor, NavOutput,
                                         SensorStatus, Snapshot, Telemetry)
from autopilot.mavlink.text_gate import SaturationMeter, StateNotice, TextGate


class GcsSurface:
    def __init__(self, mav, core: VehicleCore, esc_bus: str = "can", signing=None):
        self.mav = mav
        self.signing = signing                 # VehicleSigning of the GCS link, or None
        self.core = core
        self.esc_bus = esc_bus                 # "can" | "serial": ESC_INFO's connection type
        # 10 re-requests per item (the spec leaves the count open): a lossy acoustic or tether
        # link at 20% loss each way still completes long uploads.
        self.mission = MissionProtocol(mav, core.missions, max_retries=10,
                                       on_new_mission=core.mission_replaced)
        problem = self.mission.revalidate()
        if problem:
            core.state_problem(problem)
        self.telemetry = Telemetry(mav)
        hooks = CommandHooks(has_mission=core.has_mission, mission_start=core.mission_start,
                             set_mission_current=self._set_current, set_home=core.set_home,
                             change_speed=core.change_speed, motor_test=core.do_motor_test,
                             reposition=core.reposition, condition_yaw=core.condition_yaw)
        self.commands = CommandProtocol(mav, core.vehicle, hooks, telemetry=self.telemetry)
        self.params = ParamProtocol(mav, core.params)
        self.ftp = FtpService(mav)             # a NAK for every request: no files
        self.gate = GcsFilter(core.params)     # SYSID_MYGCS / SYSID_ENFORCE
        self.heartbeats = GcsHeartbeatMonitor(self.gate.my_gcs())
        self.pilot = PilotInput()
        self.nav = NavOutput()
        self.texts = TextGate()                # an identical text at most once per 5 s
        self.saturation_notice = StateNotice()  # thrust saturation: no flapping texts ...
        self.saturation = SaturationMeter()    # ... but NAMED_VALUE_FLOAT SATURATN at 1 Hz
        self._text_time = -math.inf            # the vehicle time of the last report
        self._outbox: list = []

    # ------------------------------------------------------------------ messages in
    def ground_input(self, wall_s: float) -> GroundInput:
        return GroundInput(self.pilot, self.heartbeats.age(wall_s), wall_s)

    def handle(self, msg, wall_s: float, sim_s: float) -> list:
        """The answers to one ground-station message, after the SYSID_MYGCS / SYSID_ENFORCE
        filter (autopilot/mavlink/gcs_filter.py)."""
        if not self.gate.allows(msg):
            return self.gate.refusal(msg, self.mav, self.params, self.mission)
        kind = msg.get_type()
        out: list = []
        if kind == "HEARTBEAT":
            self.heartbeats.gcs_sysid = self.gate.my_gcs()
            self.heartbeats.handle(msg, wall_s)
        elif kind.startswith("PARAM_"):
            out = self.params.handle(msg, wall_s)
        elif kind.startswith("MISSION_"):
            out = self.mission.handle(msg, wall_s)
        elif kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            out = self.commands.handle(msg, wall_s)
        elif kind == "REQUEST_DATA_STREAM":
            out = self.telemetry.handle(msg, wall_s)
        elif kind == "FILE_TRANSFER_PROTOCOL":
            out = self.ftp.handle(msg)
        elif kind == "MANUAL_CONTROL" and msg.target in (0, 1):
            self.heartbeats.seen(wall_s)        # ArduSub: it counts as the GCS's heartbeat
            buttons = (msg.buttons & 0xFFFF) | ((getattr(msg, "buttons2", 0) or 0) & 0xFFFF) << 16
            self.pilot = self.core.manual_control(sim_s, msg.x, msg.y, msg.z, msg.r, buttons)
        elif kind == "RC_CHANNELS_OVERRIDE" \
                and addressed_to(msg, self.mav.srcSystem, self.mav.srcComponent):
            self.heartbeats.seen(wall_s)        # ArduPilot: sysid_mygcs_seen
            self.core.rc_override(sim_s, [getattr(msg, f"chan{i}_raw", UINT16_MAX)
                                          for i in range(1, 19)])
        elif kind.startswith("SET_POSITION_TARGET_"):
            self._position_target(kind, msg, sim_s)
        elif kind == "SETUP_SIGNING" and self.signing is not None \
                and addressed_to(msg, self.mav.srcSystem, self.mav.srcComponent):
            out = self.telemetry.statustext(
                *self.signing.handle_setup(msg, self.core.vehicle.armed))
        return out + self._drain()

    def _position_target(self, kind: str, msg, sim_s: float) -> None:
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            self.core.guided_target(sim_s, msg.x, msg.y, msg.z, msg.yaw, msg.type_mask)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            north, east, _ = self.core.home.to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
            self.core.guided_target(sim_s, north, east, -msg.alt, msg.yaw, msg.type_mask)

    def _set_current(self, seq: int):
        if not self.mission.can_set_current(seq):
            return (False, f"no mission item {seq}")
        self._outbox += self.mission.set_current(seq)
        return True

    def poll(self, wall_s: float) -> list:
        return self.params.poll(wall_s) + self.mission.poll(wall_s) + self._drain()

    def flush(self, wall_s: float) -> None:
        """Save changed parameters now (shutdown)."""
        self.params.flush(wall_s)

    def _drain(self) -> list:
        out, self._outbox = self._outbox, []
        return out + self.encode_events(self.core.take_events())

    # ------------------------------------------------------------------ messages out
    def encode_events(self, events: list) -> list:
        out: list = []
        for ev in events:
            if isinstance(ev, Text):
                if self.texts.allow(ev.text, ev.severity, self._text_time):
                    out += self.telemetry.statustext(ev.text, ev.severity)
            elif isinstance(ev, ItemReached):
                out += self.mission.reached(ev.seq)
            elif isinstance(ev, CurrentItem):
                out.append(self.mission.current_message(ev.seq))
            elif isinstance(ev, NamedValue):
                out.append(self.mav.named_value_float_encode(
                    int(ev.time_s * 1000) & 0xFFFFFFFF, ev.name.encode(), ev.value))
        return out

    def report(self, t: float, events: list, commands, saturated: bool, escs,
               esc_timeout_s: float, load: float = 0.0) -> list:
        """This tick's events, the saturation notice, and the telemetry due. ``escs``: the
        output's ThrusterReports (None: no ESC feedback, HIL); ``load``: the main loop's,
        0..1 (runtime.LoopLoad)."""
        self._text_time = t
        out = self.encode_events(events)
        self.saturation.add(t, saturated)
        notice = self.saturation_notice.update(saturated, t)
        if notice is not None:
            out += self.encode_events([Text("Thrust saturated: demand beyond thruster limits"
                                            if notice else "Thrust back within limits")])

        def snapshot() -> Snapshot:             # built only when telemetry reads it
            return self._snapshot(t, commands, saturated, escs, esc_timeout_s, load)

        if self.telemetry.quiet(t, snapshot):
            return out
        return out + self.telemetry.due(t, snapshot())

    def _snapshot(self, t: float, commands, saturated: bool, escs,
                  esc_timeout_s: float, load: float) -> Snapshot:
        """What the telemetry of tick ``t`` reads."""
        core = self.core
        lat, lon = core.home_lat_lon
        return Snapshot(time_s=t, estimate=core.estimate, vehicle=core.vehicle,
                        commands=commands, home_lat_deg=lat, home_lon_deg=lon,
                        current_ned=core.current_estimate, nav=self._nav(),
                        mission_current=self.mission.mission_current,
                        motors_healthy=not saturated, escs=escs,
                        esc_healthy=core.health.healthy if escs is not None else None,
                        esc_bus=self.esc_bus, esc_timeout_s=esc_timeout_s,
                        sensors=sensor_status(core), saturation=self.saturation.fraction,
                        depth_sensor=core.depth_sensor, rangefinder=_range(core),
                        rc_channels=lambda: core.rc.pwm(t), load=load,
                        **_power_fields(core, escs))

    def idle_status(self, t: float) -> list:
        """HEARTBEAT and SYS_STATUS outside the ticks: the ground station sees which sensors
        are gone while the sensor link is silent or down."""
        snap = self._idle_snapshot(t)
        return [m for m in (self.telemetry.build(HEARTBEAT, snap),
                            self.telemetry.build(SYS_STATUS, snap)) if m is not None]

    def _idle_snapshot(self, t: float) -> Snapshot:
        """The last tick's snapshot (thrusters, battery as they were last known) with the
        sensors as they are now; a bare one before any tick."""
        last = self.telemetry.last_snapshot
        if last is None:
            return Snapshot(time_s=t, estimate=self.core.estimate, vehicle=self.core.vehicle,
                            sensors=sensor_status(self.core))
        return dataclasses.replace(last, time_s=t, vehicle=self.core.vehicle,
                                   sensors=sensor_status(self.core))

    def statustext(self, text: str, severity: int = SEVERITY_INFO) -> list:
        return self.telemetry.statustext(text, severity)

    def _nav(self) -> NavOutput:
        ref, est = self.core.reference, self.core.estimate
        if ref is None or est is None:
            return self.nav
        (xd, yd, zd, psid), (x, y, z, _) = ref.eta_d, est.state.eta
        dn, de = xd - x, yd - y
        distance = math.hypot(dn, de)
        self.nav = NavOutput(nav_bearing_deg=math.degrees(psid) % 360.0,
                             target_bearing_deg=math.degrees(math.atan2(de, dn)) % 360.0,
                             wp_dist_m=distance, alt_error_m=z - zd, xtrack_error_m=distance)
        return self.nav


def _battery_voltage(escs) -> float | None:
    """The supply voltage the ESCs measure (the highest: a silent ESC reports nothing)."""
    volts = [r.voltage_v for r in escs or () if r.last_seen_s is not None and r.voltage_v > 0]
    return max(volts) if volts else None


def _health(states: dict, *names: str) -> bool | None:
    """One SYS_STATUS bit from the sensor-health states: None if none of ``names`` ever
    delivered, True if any is ok."""
    delivered = False
    for name in names:
        state = states.get(name, "absent")
        if state == "ok":
            return True
        delivered = delivered or state != "absent"
    return False if delivered else None


def sensor_status(core) -> SensorStatus:
    """SYS_STATUS's sensors: the sensor-health states of the last tick (all onboard sensors
    unhealthy while the sensor link is silent or down), the battery failsafe."""
    v = core.vehicle
    states = {} if v.failsafe_sensors else core.sensor_states
    battery = None if core.power is None else v.battery.level == 0
    imu = bool(_health(states, "imu"))
    return SensorStatus(gyro=imu, accel=imu, mag=bool(_health(states, "compass")),
                        pressure=bool(_health(states, "depth")),
                        gps=_health(states, "gps", "usbl"), battery=battery,
                        dvl=_health(states, "dvl_bottom", "dvl_water"),
                        rangefinder=_health(states, "rangefinder"))


def _range(core):
    """The DVL's last range while the rangefinder is healthy (ArduSub streams DISTANCE_SENSOR
    and RANGEFINDER only while it has data), else None: nothing sent."""
    ok = not core.vehicle.failsafe_sensors and core.sensor_states.get("rangefinder") == "ok"
    return core.rangefinder if ok else None


def _power_fields(core, escs) -> dict:
    """The snapshot's battery: the power module's sample when there is one (SYS_STATUS voltage,
    current, remaining), else the ESCs' supply voltage."""
    p = core.power
    if p is None:
        return {"battery_voltage_v": _battery_voltage(escs)}
    v = core.vehicle
    return {"battery_voltage_v": p.voltage_v, "battery_current_a": p.current_a,
            "battery_consumed_mah": p.consumed_mah,
            "battery_remaining_pct": remaining_pct(p, v.settings.battery.capacity_mah)}
