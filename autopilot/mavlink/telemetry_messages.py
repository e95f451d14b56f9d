"""Telemetry messages: one encoder per message from a ``Snapshot`` of the vehicle (what the
core and the outputs say at this tick), for the scheduler in autopilot/mavlink/telemetry.py.
Pure: no clock, no socket; pymavlink message objects out, the link packs them.

ESC_STATUS (291) and ESC_INFO (290) are common.xml's ESC messages, as PX4 streams them (at the
~10 Hz and 1 Hz the definitions recommend) and QGroundControl reads them (its ESC status fact
group); ArduPilot sends its own ESC_TELEMETRY_1_TO_4 (ardupilotmega.xml only) instead, in
EXTRA3, so they sit in EXTRA3 here too: a stream request for that group (QGC's ArduSub plugin
asks for 3 Hz) sets both, as it sets ArduSub's ESC telemetry; SET_MESSAGE_INTERVAL tunes each.
One message per group of four ESCs (``index`` = first ESC of the group), built only when the
snapshot has ESC reports (``Snapshot.escs``; HIL has none, so nothing is sent). ESC_INFO:
``info`` bit k set when ESC index+k was heard within ``Snapshot.esc_timeout_s``, failure flag
GENERIC when its report says faulted (a silent ESC: no flag, offline). The pymavlink common
dialect in use has neither: their classes are in autopilot/protocol/mavlink_dialect.py.

BATTERY_STATUS (all fields "unknown" unless the snapshot has a voltage) is there because
QGroundControl's APM plugin re-sends its stream requests every time it has not seen
BATTERY_STATUS or HOME_POSITION for 10 s (APMFirmwarePlugin::adjustIncomingMavlinkMessage);
QGC also asks for HOME_POSITION and EXTENDED_SYS_STATE at 1 Hz with SET_MESSAGE_INTERVAL.
DISTANCE_SENSOR and RANGEFINDER: autopilot/mavlink/range_messages.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

from autopilot.core.vehicle import DEPTH_CONTROL, POSITION_CONTROL, Mode
from autopilot.geodesy import HomeFrame
from autopilot.hydrostatics import pressure_from_depth
from autopilot.messages import Estimate, RangeSample, ThrusterReport
from autopilot.model import finite
from autopilot.protocol.mavlink_dialect import (
    ESC_CONNECTION_TYPE_CAN, ESC_CONNECTION_TYPE_SERIAL, ESC_FAILURE_GENERIC, ESC_FAILURE_NONE,
    ESC_INFO, ESC_STATUS, ESCS_PER_MESSAGE, INT16_MAX, MAX_ESCS, RANGEFINDER,
    MAVLink_esc_info_message, MAVLink_esc_status_message, mavlink)
from autopilot.mavlink.range_messages import distance_sensor, rangefinder

MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3

# DESIGN 3: MISSION_INT, COMMAND_INT, MAVLINK2, PARAM_FLOAT; plus PARAM_ENCODE_C_CAST, the
# encoding autopilot/mavlink/params.py uses (as ArduPilot, which also declares it). Not
# MISSION_FLOAT (MISSION_ITEM is deprecated) nor SET_POSITION_TARGET_* (nothing handles those
# messages yet): a capability bit is a promise.
DEFAULT_CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                        | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)

HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
SYS_STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
SCALED_PRESSURE = mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE
SCALED_PRESSURE2 = mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
SERVO_OUTPUT_RAW = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW
RC_CHANNELS = mavlink.MAVLINK_MSG_ID_RC_CHANNELS
MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
NAV_CONTROLLER_OUTPUT = mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT
VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
BATTERY_STATUS = mavlink.MAVLINK_MSG_ID_BATTERY_STATUS
AUTOPILOT_VERSION = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
HOME_POSITION = mavlink.MAVLINK_MSG_ID_HOME_POSITION
EXTENDED_SYS_STATE = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
NAMED_VALUE_FLOAT = mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT
ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
GPS_RAW_INT = mavlink.MAVLINK_MSG_ID_GPS_RAW_INT
DISTANCE_SENSOR = mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR

# SYS_STATUS bits
_CONTROL_BITS = (mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                 | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                 | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                 | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                 | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                 | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                 | mavlink.MAV_SYS_STATUS_AHRS
                 | mavlink.MAV_SYS_STATUS_PREARM_CHECK)


@dataclass
class SensorStatus:
    """Per sensor: None absent, True present and healthy, False present and unhealthy."""

    gyro: bool | None = True
    accel: bool | None = True
    mag: bool | None = True
    pressure: bool | None = True
    gps: bool | None = None          # the horizontal position fix (GPS at the surface, USBL)
    battery: bool | None = None      # the power module: healthy unless a battery failsafe
    dvl: bool | None = None          # VISION_POSITION, as ArduSub reports a DVL
    rangefinder: bool | None = None  # LASER_POSITION, ArduSub's rangefinder bit: the DVL's range


@dataclass
class NavOutput:
    """Guidance figures for NAV_CONTROLLER_OUTPUT (deg, m)."""

    nav_bearing_deg: float = 0.0     # desired heading
    target_bearing_deg: float = 0.0  # bearing to the current waypoint
    wp_dist_m: float = 0.0
    alt_error_m: float = 0.0
    xtrack_error_m: float = 0.0


@dataclass
class Snapshot:
    """What telemetry reports, from the caller, each call."""

    time_s: float
    estimate: Estimate | None
    vehicle: object                            # autopilot.core.vehicle.Vehicle (duck-typed)
    commands: Sequence[float] = ()             # normalised thruster commands, -1..1
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    home_alt_m: float = 0.0                    # DESIGN 2: home lies on the water surface
    current_ned: Sequence[float] | None = None  # observer's current (m/s); else estimate's
    nav: NavOutput | None = None
    mission_current: Callable[[], object] | None = None   # -> MISSION_CURRENT message or None
    pressure_pa: float | None = None           # absolute; else from the depth estimate
    temperature_c: float | None = None
    depth_sensor: object | None = None         # the last DepthSample (SCALED_PRESSURE2)
    rangefinder: RangeSample | None = None     # the DVL's range while healthy (DISTANCE_SENSOR)
    sensors: SensorStatus = field(default_factory=SensorStatus)
    motors_healthy: bool = True                # False while thrust saturates
    throttle_pct: float | None = None          # VFR_HUD throttle; else peak |command|
    load: float = 0.0                          # main-loop load, 0..1 (SYS_STATUS.load)
    battery_voltage_v: float | None = None
    battery_current_a: float | None = None     # the power module's (SYS_STATUS, BATTERY_STATUS)
    battery_consumed_mah: float | None = None
    battery_remaining_pct: int = -1
    escs: Sequence[ThrusterReport] | None = None   # ESC k = escs[k]; None: no ESC feedback
    esc_healthy: Sequence[bool] | None = None  # ThrusterHealth.healthy; a False clears the
                                               # SYS_STATUS motor-outputs health
    esc_bus: str = "can"                       # the output type: "can", else SERIAL
    esc_timeout_s: float = 0.5                 # heard within this (s): online in ESC_INFO
    saturation: float | None = None            # fraction of the last second's ticks saturated
    rc_channels: Callable[[], Sequence[int]] | None = None   # -> the 18 channels' PWM the
                                               # vehicle acts on (RcOverride.pwm); called
                                               # only when RC_CHANNELS is due


def _i(x, lo: int, hi: int, default: int = 0) -> int:
    """round and clamp to an integer field; non-finite -> default (pymavlink must not raise)."""
    if not finite(x):
        return default
    return max(lo, min(hi, int(round(x))))


def _cdegc(temperature_c: float | None) -> int:
    """ESC_INFO.temperature (cdegC); INT16_MAX when not supplied (None, NaN)."""
    if temperature_c is None:
        return INT16_MAX
    return _i(temperature_c * 100.0, -32768, INT16_MAX - 1, INT16_MAX)


def _esc_groups(escs: Sequence[ThrusterReport]) -> list[tuple[int, list[ThrusterReport | None]]]:
    """(index of the first ESC, its four reports padded with None), one per ESC message."""
    out = []
    for first in range(0, min(len(escs), MAX_ESCS), ESCS_PER_MESSAGE):
        group: list[ThrusterReport | None] = list(escs[first:first + ESCS_PER_MESSAGE])
        out.append((first, group + [None] * (ESCS_PER_MESSAGE - len(group))))
    return out


def _esc_online(snap: Snapshot, report: ThrusterReport | None) -> bool:
    """Heard within ``snap.esc_timeout_s``; never heard, or a NaN time: offline."""
    if report is None or report.last_seen_s is None:
        return False
    return snap.time_s - report.last_seen_s <= snap.esc_timeout_s


def statustext(mav, text: str, severity: int = mavlink.MAV_SEVERITY_INFO,
               chunk_id: int = 0) -> list:
    """STATUSTEXT, in 50-byte chunks sharing ``chunk_id`` (non-zero) when longer (MAVLink 2
    STATUSTEXT id/chunk_seq; a last chunk of exactly 50 bytes is followed by an empty one)."""
    data = text.encode("utf-8", "replace")
    if len(data) <= 50:
        return [mav.statustext_encode(severity, data)]
    chunk_id = chunk_id or 1
    chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
    if len(chunks[-1]) == 50:
        chunks.append(b"")
    return [mav.statustext_encode(severity, c, chunk_id, n) for n, c in enumerate(chunks)]


class MessageBuilder:
    """The encoders, by message id (``BUILDERS``); ``build(msg_id, snap)`` -> a message, a list
    of them (NAMED_VALUE_FLOAT), or None when it cannot be built now."""

    def __init__(self, mav):
        self.mav = mav
        self._home_key = None
        self._home: HomeFrame | None = None
        self._esc_info_counter = 0

    def build(self, msg_id: int, snap: Snapshot):
        builder = self.BUILDERS.get(msg_id)
        return builder(self, snap) if builder is not None else None

    def _homeframe(self, snap: Snapshot) -> HomeFrame | None:
        if not (finite(snap.home_lat_deg) and finite(snap.home_lon_deg)):
            return None
        key = (snap.home_lat_deg, snap.home_lon_deg, snap.home_alt_m)
        if key != self._home_key:
            self._home_key, self._home = key, HomeFrame(*key)
        return self._home

    @staticmethod
    def _boot_ms(snap: Snapshot) -> int:
        return int(snap.time_s * 1e3) & 0xFFFFFFFF if finite(snap.time_s) else 0

    @staticmethod
    def _ned_velocity(est: Estimate):
        (_, _, _, psi), nu = est.state.eta, est.state.nu
        c, s = math.cos(psi), math.sin(psi)
        return c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]

    def _heartbeat(self, snap):
        v = snap.vehicle
        return self.mav.heartbeat_encode(MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA,
                                         v.base_mode, v.custom_mode, v.system_status)

    def _attitude(self, snap):
        e = snap.estimate
        if e is None:
            return None
        psi, r = e.state.eta[3], e.state.nu[3]
        yaw = math.atan2(math.sin(psi), math.cos(psi))           # ATTITUDE.yaw: -pi..pi
        return self.mav.attitude_encode(self._boot_ms(snap), 0.0, 0.0, yaw, 0.0, 0.0, r)

    def _attitude_quaternion(self, snap):
        e = snap.estimate
        if e is None:
            return None
        half = 0.5 * e.state.eta[3]                  # roll = pitch = 0: a rotation about z
        return self.mav.attitude_quaternion_encode(self._boot_ms(snap), math.cos(half), 0.0,
                                                   0.0, math.sin(half), 0.0, 0.0,
                                                   e.state.nu[3], [0.0] * 4)

    def _gps_raw(self, snap):
        """The position the estimate holds around home as the GPS a GCS expects: fix 3D while
        it is valid; else NO_FIX (1) with a position sensor, NO_GPS (0) without (ArduPilot)."""
        e, home = snap.estimate, self._homeframe(snap)
        if e is None or home is None:
            return None
        (x, y, z, _), (vn, ve, _) = e.state.eta, self._ned_velocity(e)
        lat, lon, _ = home.to_geodetic(x, y, z)
        fix = e.position_valid and finite(e.position_sigma_m)
        fix_type = (mavlink.GPS_FIX_TYPE_3D_FIX if fix else mavlink.GPS_FIX_TYPE_NO_FIX
                    if snap.sensors.gps is not None else mavlink.GPS_FIX_TYPE_NO_GPS)
        i32, u16 = 2 ** 31 - 1, 65535
        sigma = e.position_sigma_m if fix else math.nan
        return self.mav.gps_raw_int_encode(
            self._time_us(snap), fix_type, _i(lat * 1e7, -i32, i32), _i(lon * 1e7, -i32, i32),
            _i((snap.home_alt_m - z) * 1e3, -i32, i32),              # alt = -depth (AMSL)
            100 if fix else u16, 100 if fix else u16,                # HDOP, VDOP 1.0
            _i(math.hypot(vn, ve) * 100, 0, u16 - 1, u16),
            _i(math.degrees(math.atan2(ve, vn)) % 360.0 * 100, 0, 35999, u16),
            10 if fix else 0, 0, _i(sigma * 1e3, 0, 2 ** 32 - 1), 100 if fix else 0)

    def _local_position(self, snap):
        if snap.estimate is None:
            return None
        (x, y, z, _), (vn, ve, vd) = snap.estimate.state.eta, self._ned_velocity(snap.estimate)
        return self.mav.local_position_ned_encode(self._boot_ms(snap), x, y, z, vn, ve, vd)

    def _global_position(self, snap):
        if snap.estimate is None:
            return None
        (x, y, z, psi), (vn, ve, vd) = snap.estimate.state.eta, self._ned_velocity(snap.estimate)
        home = self._homeframe(snap)
        if home is not None:
            lat, lon, alt = home.to_geodetic(x, y, z)
        else:
            lat = lon = 0.0            # no home yet: position unknown, depth still reported
            alt = snap.home_alt_m - z
        i32 = 2 ** 31 - 1
        return self.mav.global_position_int_encode(
            self._boot_ms(snap), _i(lat * 1e7, -i32, i32), _i(lon * 1e7, -i32, i32),
            _i(alt * 1e3, -i32, i32), _i(-z * 1e3, -i32, i32),        # relative_alt = -depth
            _i(vn * 100, -32767, 32767), _i(ve * 100, -32767, 32767),
            _i(vd * 100, -32767, 32767),
            _i(math.degrees(psi) % 360.0 * 100, 0, 35999, 65535))

    def _vfr_hud(self, snap):
        e = snap.estimate
        if e is None:
            return None
        vn, ve, vd = self._ned_velocity(e)
        nu_r = e.state.nu_r
        if snap.throttle_pct is not None:
            throttle = snap.throttle_pct
        else:
            cmds = snap.commands if snap.vehicle.thrust_allowed else ()
            throttle = 100.0 * max((abs(c) for c in cmds), default=0.0)
        heading = math.degrees(e.state.eta[3]) % 360.0
        return self.mav.vfr_hud_encode(
            math.hypot(nu_r[0], nu_r[1]), math.hypot(vn, ve), _i(heading, 0, 359),
            _i(throttle, 0, 100), -e.state.eta[2], -vd)

    def _sys_status(self, snap):
        v, sen = snap.vehicle, snap.sensors
        present = enabled = health = 0
        for bit, st in ((mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO, sen.gyro),
                        (mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL, sen.accel),
                        (mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG, sen.mag),
                        (mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, sen.pressure),
                        (mavlink.MAV_SYS_STATUS_SENSOR_GPS, sen.gps),
                        (mavlink.MAV_SYS_STATUS_SENSOR_BATTERY, sen.battery),
                        (mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION, sen.dvl),
                        (mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION, sen.rangefinder)):
            if st is not None:
                present |= bit
                enabled |= bit
                if st:
                    health |= bit
        present |= _CONTROL_BITS
        mode = int(v.mode)
        if mode != Mode.MANUAL:                  # MANUAL: no stabilisation
            enabled |= (mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                        | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                        | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION)
        if mode in DEPTH_CONTROL:
            enabled |= mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        if mode in POSITION_CONTROL:
            enabled |= mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        if v.armed:
            enabled |= mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        enabled |= mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        health |= (mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL)
        e = snap.estimate
        if e is not None and not v.failsafes & {"ekf", "imu", "sensors"}:
            health |= mavlink.MAV_SYS_STATUS_AHRS
            if e.position_valid:
                health |= mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        escs_ok = snap.esc_healthy is None or all(snap.esc_healthy)
        if snap.motors_healthy and escs_ok:
            health |= mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if v.armed or v.arming_checks().ok:
            health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK    # QGC's "Ready to dive"
        settings = getattr(v, "settings", None)
        if getattr(settings, "depth_max_m", 0.0) > 0.0:      # the depth fence, FENCE_ALT_MIN
            present |= mavlink.MAV_SYS_STATUS_GEOFENCE
            enabled |= mavlink.MAV_SYS_STATUS_GEOFENCE
            if not getattr(v, "failsafe_depth", False):      # unhealthy only while breached
                health |= mavlink.MAV_SYS_STATUS_GEOFENCE
        volt = (_i(snap.battery_voltage_v * 1e3, 0, 65534, 65535)
                if snap.battery_voltage_v is not None else 65535)
        return self.mav.sys_status_encode(present, enabled, health, _i(snap.load * 1000, 0, 1000),
                                          volt, _current_ca(snap), snap.battery_remaining_pct,
                                          0, 0, 0, 0, 0, 0)

    def _scaled_pressure(self, snap):
        p = snap.pressure_pa
        if p is None:
            e = snap.estimate
            if e is None:
                return None
            p = pressure_from_depth(e.state.eta[2])
        temp = _i(snap.temperature_c * 100, -32767, 32767) if snap.temperature_c is not None else 0
        return self.mav.scaled_pressure_encode(self._boot_ms(snap), p / 100.0, 0.0, temp)

    def _scaled_pressure2(self, snap):
        """The external pressure sensor (ArduSub's second barometer, the depth sensor): its
        absolute pressure and the water temperature; nothing until it has given a reading."""
        d = snap.depth_sensor
        if d is None:
            return None
        p = d.abs_pressure_pa if d.abs_pressure_pa is not None else pressure_from_depth(d.depth_m)
        temp = _i(d.temperature_c * 100, -32767, 32767) if d.temperature_c is not None else 0
        return self.mav.scaled_pressure2_encode(self._boot_ms(snap), p / 100.0, 0.0, temp)

    def _servo_output(self, snap):
        allowed = snap.vehicle.thrust_allowed
        pwm = [0] * 16
        for k, c in enumerate(list(snap.commands)[:16]):
            c = max(-1.0, min(1.0, c)) if (allowed and finite(c)) else 0.0
            pwm[k] = int(round(1500 + 400 * c))                 # 1100..1900, 1500 neutral
        return self.mav.servo_output_raw_encode(int(snap.time_s * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def _rc_channels(self, snap):
        """ArduPilot's send_rc_channels: chancount the channels with a value (no receiver to
        count them), rssi 255 (unknown: no radio link)."""
        if snap.rc_channels is None:
            return None
        pwm = list(snap.rc_channels())
        count = max((k + 1 for k, v in enumerate(pwm) if v), default=0)
        return self.mav.rc_channels_encode(self._boot_ms(snap), count, *pwm, 255)

    def _mission_current(self, snap):
        return snap.mission_current() if snap.mission_current is not None else None

    def _nav_output(self, snap):
        n = snap.nav
        if n is None:
            return None
        return self.mav.nav_controller_output_encode(
            0.0, 0.0, _i(n.nav_bearing_deg, -32767, 32767), _i(n.target_bearing_deg, -32767, 32767),
            _i(n.wp_dist_m, 0, 65535), n.alt_error_m, 0.0, n.xtrack_error_m)

    def _home_position(self, snap):
        home = self._homeframe(snap)
        if home is None:
            return None
        return self.mav.home_position_encode(
            _i(home.lat0 * 1e7, -2 ** 31, 2 ** 31 - 1), _i(home.lon0 * 1e7, -2 ** 31, 2 ** 31 - 1),
            _i(home.alt0 * 1e3, -2 ** 31, 2 ** 31 - 1), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
            0.0, 0.0, 0.0, self._time_us(snap))

    def _current(self, snap):
        cur = snap.current_ned
        if cur is None:
            if snap.estimate is None:
                return None
            cur = snap.estimate.current_ned
        vn, ve = cur[0], cur[1]
        ms = self._boot_ms(snap)
        out = [self.mav.named_value_float_encode(ms, b"CUR_SPD", math.hypot(vn, ve)),
               self.mav.named_value_float_encode(
                   ms, b"CUR_DIR", math.degrees(math.atan2(ve, vn)) % 360.0)]  # towards, deg
        if snap.saturation is not None:
            out.append(self.mav.named_value_float_encode(ms, b"SATURATN", snap.saturation))
        return out

    def _battery(self, snap):
        volts = [65535] * 10                                     # UINT16_MAX: unknown
        if snap.battery_voltage_v is not None:
            volts[0] = _i(snap.battery_voltage_v * 1e3, 0, 65534, 65535)
        consumed = (-1 if snap.battery_consumed_mah is None
                    else _i(snap.battery_consumed_mah, 0, 2**31 - 1, -1))
        return self.mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_UNKNOWN,
                                              mavlink.MAV_BATTERY_TYPE_UNKNOWN, 32767, volts,
                                              _current_ca(snap), consumed, -1,
                                              snap.battery_remaining_pct)

    @staticmethod
    def _time_us(snap: Snapshot) -> int:
        """time_usec (us since boot): 0 for a NaN or negative time."""
        return int(max(0.0, snap.time_s) * 1e6) if finite(snap.time_s) else 0

    def _esc_status(self, snap):
        if snap.escs is None:
            return None
        t_us = self._time_us(snap)
        out = []
        for first, group in _esc_groups(snap.escs):
            rpm = [_i(r.rpm, -2 ** 31, 2 ** 31 - 1) if r else 0 for r in group]
            volts = [float(r.voltage_v) if r else 0.0 for r in group]
            amps = [float(r.current_a) if r else 0.0 for r in group]
            out.append(MAVLink_esc_status_message(first, t_us, rpm, volts, amps))
        return out

    def _esc_info(self, snap):
        if snap.escs is None:
            return None
        t_us = self._time_us(snap)
        count = min(len(snap.escs), MAX_ESCS)
        bus = ESC_CONNECTION_TYPE_CAN if snap.esc_bus == "can" else ESC_CONNECTION_TYPE_SERIAL
        out = []
        for first, group in _esc_groups(snap.escs):
            online = sum(1 << k for k, r in enumerate(group) if _esc_online(snap, r))
            flags = [ESC_FAILURE_GENERIC if r and r.faulted else ESC_FAILURE_NONE for r in group]
            errors = [_i(r.error_count, 0, 2 ** 32 - 1) if r else 0 for r in group]
            temps = [_cdegc(r.temperature_c) if r else INT16_MAX for r in group]
            out.append(MAVLink_esc_info_message(first, t_us, self._esc_info_counter, count, bus,
                                                online, flags, errors, temps))
            self._esc_info_counter = (self._esc_info_counter + 1) & 0xFFFF
        return out

    def _extended_sys_state(self, snap):
        """ON_GROUND disarmed, IN_AIR (under way) armed: MAVSDK's in_air and QGC read it."""
        landed = (mavlink.MAV_LANDED_STATE_IN_AIR if snap.vehicle.armed
                  else mavlink.MAV_LANDED_STATE_ON_GROUND)
        return self.mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)

    BUILDERS = {
        HEARTBEAT: _heartbeat, SYS_STATUS: _sys_status, ATTITUDE: _attitude,
        GLOBAL_POSITION_INT: _global_position, LOCAL_POSITION_NED: _local_position,
        VFR_HUD: _vfr_hud, SCALED_PRESSURE: _scaled_pressure, SCALED_PRESSURE2: _scaled_pressure2,
        SERVO_OUTPUT_RAW: _servo_output, RC_CHANNELS: _rc_channels,
        MISSION_CURRENT: _mission_current, NAV_CONTROLLER_OUTPUT: _nav_output,
        HOME_POSITION: _home_position, NAMED_VALUE_FLOAT: _current, BATTERY_STATUS: _battery,
        EXTENDED_SYS_STATE: _extended_sys_state, ESC_STATUS: _esc_status, ESC_INFO: _esc_info,
        ATTITUDE_QUATERNION: _attitude_quaternion, GPS_RAW_INT: _gps_raw,
        DISTANCE_SENSOR: distance_sensor, RANGEFINDER: rangefinder,
    }


def _current_ca(snap: Snapshot) -> int:
    """The power module's current in cA; -1 unknown."""
    a = snap.battery_current_a
    return -1 if a is None else _i(a * 100.0, -32767, 32767, -1)
