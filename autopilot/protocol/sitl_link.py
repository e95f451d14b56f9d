"""The lockstep wire format (docs/sitl_protocol.md), both directions: the SITL's encoding of
sensor samples and the autopilot's decoding of them (on the vehicle the same messages come from
the sensor board), and the HIL_ACTUATOR_CONTROLS the autopilot answers each tick with.

Message choices:
- IMU, magnetometer, pressure: HIL_SENSOR (``fields_updated`` says which groups are fresh).
  HIL_SENSOR is the last message of a tick: the autopilot runs one iteration on it and answers
  HIL_ACTUATOR_CONTROLS echoing its ``time_usec``.
- GPS: HIL_GPS (lat/lon around the scenario's home, eph in cm as PX4 reads it).
- Acoustic (USBL) or ideal position fix: ODOMETRY, frame LOCAL_NED, position only.
- DVL bottom track: ODOMETRY frame LOCAL_FRD -> child BODY_FRD, velocity only (what ArduPilot
  accepts for a DVL); water track: ODOMETRY frame BODY_FRD -> BODY_FRD (our convention: there
  is no common message for velocity through the water).
- DVL range to the bottom (its altitude): DISTANCE_SENSOR facing down (orientation
  PITCH_270), what a Water Linked or Nortek DVL driver gives ArduSub as its rangefinder; cm,
  covariance in cm^2 (255 unknown). Sent only over a seabed, while the DVL has bottom lock.
- Ground truth: HIL_STATE_QUATERNION (for ground stations and the tlog; metrics use the SITL's
  own exact log).
- The answer: HIL_ACTUATOR_CONTROLS with the commands in ``controls`` (``flags`` FLAG_LOCKSTEP),
  or, with the thrusters on a bus (CAN, serial), ``controls`` NaN and ``flags`` naming the bus
  sequence number of the tick's command (``echo_flags`` / ``echo_sequence``).
"""
from __future__ import annotations

import math
import struct
from typing import Final

from autopilot.geodesy import HomeFrame
from autopilot.hydrostatics import depth_from_pressure
from autopilot.messages import (DepthSample, DvlVelocity, ImuSample, PositionFix,
                                EnclosureSample, LeakSample, PowerSample, PressureSample,
                                RangeSample)
from autopilot.scalars import finite
from autopilot.protocol.frames import encode, encode_payload
from autopilot.protocol.mavlink_dialect import mavlink

SITL_SYSID, SITL_COMPID = 1, 200
NAN: Final = float("nan")
NAN4 = [NAN] * 4
NAN21 = [NAN] + [0.0] * 20
ZERO3 = (0.0, 0.0, 0.0)
FLT_MAX: Final = 3.4028234663852886e38        # the largest float32: MAVLink's float fields

# HIL_SENSOR.fields_updated
IMU_BITS: Final = 0x7 | 0x38                  # accel, gyro
MAG_BITS: Final = 0x1C0
ABS_PRESSURE_BIT: Final = 0x200
TEMPERATURE_BIT: Final = 0x1000
# abs_pressure, pressure_alt, temperature
BARO_BITS: Final = ABS_PRESSURE_BIT | 0x800 | TEMPERATURE_BIT

# ODOMETRY frames: a position fix, DVL bottom track, water track (child frame BODY_FRD)
MAV_FRAME_LOCAL_NED: Final = mavlink.MAV_FRAME_LOCAL_NED        # 1
MAV_FRAME_BODY_FRD: Final = mavlink.MAV_FRAME_BODY_FRD          # 12
MAV_FRAME_LOCAL_FRD: Final = mavlink.MAV_FRAME_LOCAL_FRD        # 20

# DISTANCE_SENSOR: the DVL's range, facing down
MAV_SENSOR_ROTATION_PITCH_270: Final = mavlink.MAV_SENSOR_ROTATION_PITCH_270     # 25
MAV_DISTANCE_SENSOR_ULTRASOUND: Final = mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND  # acoustic, as a DVL
COVARIANCE_UNKNOWN: Final = 255

# HIL_ACTUATOR_CONTROLS
MODE_ARMED: Final = 128     # MAV_MODE_FLAG_SAFETY_ARMED, as PX4 sets it
FLAG_LOCKSTEP: Final = 1    # HIL_ACTUATOR_CONTROLS.flags bit 0: the simulation runs in lockstep
FLAG_EXTERNAL: Final = 2    # bit 1 (ours, docs/sitl_protocol.md): the commands are on the bus,
                            # bits 8-15 the bus sequence number of this tick's command
NAN16 = [math.nan] * 16

# The messages packed by frames.encode (the same bytes as pymavlink's pack; every field given,
# the extensions too): the tick's sensors, the board's status, the truth. NAMED_VALUE_INT (a
# string) goes through pymavlink.
HIL_SENSOR: Final = mavlink.MAVLink_hil_sensor_message
HIL_GPS: Final = mavlink.MAVLink_hil_gps_message
ODOMETRY: Final = mavlink.MAVLink_odometry_message
DISTANCE_SENSOR: Final = mavlink.MAVLink_distance_sensor_message
BATTERY_STATUS: Final = mavlink.MAVLink_battery_status_message
SCALED_PRESSURE: Final = mavlink.MAVLink_scaled_pressure_message
HIL_STATE_QUATERNION: Final = mavlink.MAVLink_hil_state_quaternion_message
# BATTERY_STATUS's extensions: time_remaining, charge_state, voltages_ext, mode, fault_bitmask
BATTERY_EXTENSIONS = (0, 0, [0, 0, 0, 0], 0, 0)


HIL_ACTUATOR_CONTROLS: Final = mavlink.MAVLink_hil_actuator_controls_message
assert HIL_ACTUATOR_CONTROLS.unpacker.format == "<QQ16fB"     # the wire order packed below
_ACTUATOR_HEAD: Final = struct.Struct("<QQ")      # time_usec, flags
_CONTROLS: Final = struct.Struct("<16f")
_MODE: Final = struct.Struct("<B")
_NAN16_BYTES: Final = _CONTROLS.pack(*NAN16)


def encode_actuators(mav, time_usec: int, controls, mode: int, flags: int) -> bytes:
    """HIL_ACTUATOR_CONTROLS, the autopilot's answer to a tick: ``pymavlink``'s bytes, packed
    without building the message (autopilot/protocol/frames.py); the bus modes' echo
    (``NAN16``: the values are on the bus) from its controls' kept bytes."""
    if mav.signing.sign_outgoing:
        return encode(mav, HIL_ACTUATOR_CONTROLS, time_usec, controls, mode, flags)
    body = _NAN16_BYTES if controls is NAN16 else _CONTROLS.pack(*controls[:16])
    return encode_payload(mav, HIL_ACTUATOR_CONTROLS,
                          _ACTUATOR_HEAD.pack(time_usec, flags) + body + _MODE.pack(mode))


class HilSensorFields:
    """HIL_SENSOR as the lockstep links decode it: its fields by pymavlink's names and
    ``get_type``, all SensorDecoder reads, without pymavlink's message (its generated
    constructor is interpreted Python, ~10k instructions, at every tick of the autopilot)."""

    def __init__(self, wire: tuple) -> None:
        (self.time_usec, self.xacc, self.yacc, self.zacc, self.xgyro, self.ygyro, self.zgyro,
         self.xmag, self.ymag, self.zmag, self.abs_pressure, self.diff_pressure,
         self.pressure_alt, self.temperature, self.fields_updated, self.id) = wire

    def get_type(self) -> str:
        return "HIL_SENSOR"


class ActuatorControlsFields:
    """HIL_ACTUATOR_CONTROLS as the lockstep links decode it (the SITL's every tick), as
    ``HilSensorFields``: ``time_usec``, ``controls`` (a list), ``mode``, ``flags``."""

    def __init__(self, wire: tuple) -> None:
        self.time_usec = wire[0]
        self.flags = wire[1]
        self.controls = list(wire[2:18])
        self.mode = wire[18]

    def get_type(self) -> str:
        return "HIL_ACTUATOR_CONTROLS"


# frames.parse's ``light`` for the lockstep links (autopilot/protocol/transport.py's streams):
# the two messages of every tick, by their wire order (checked here; frames unpacks them).
assert HIL_SENSOR.unpacker.format == "<QfffffffffffffIB"
assert list(HIL_SENSOR.ordered_fieldnames) == list(HIL_SENSOR.fieldnames)
TICK_MESSAGES: Final = {HIL_SENSOR: HilSensorFields, HIL_ACTUATOR_CONTROLS: ActuatorControlsFields}


def echo_flags(sequence: int | None = None) -> int:
    """The answer's ``flags``: lockstep, plus the bus and its command's sequence number when
    the commands travel on a thruster bus (``sequence`` not None)."""
    if sequence is None:
        return FLAG_LOCKSTEP
    return FLAG_LOCKSTEP | FLAG_EXTERNAL | (sequence & 0xFF) << 8


def echo_sequence(flags: int) -> int | None:
    """The bus sequence number an echo names (None: a plain HIL echo carrying the values)."""
    return (int(flags) >> 8) & 0xFF if int(flags) & FLAG_EXTERNAL else None


def _cov21(variance: float) -> list[float]:
    """Upper-triangular 6x6 covariance with ``variance`` on x, y, z (indices 0, 6, 11)."""
    cov = [0.0] * 21
    cov[0] = cov[6] = cov[11] = variance
    return cov


class SensorEncoder:
    """Sensor samples -> MAVLink messages, around a home position on the surface."""

    def __init__(self, mav: mavlink.MAVLink, home_lat_deg: float, home_lon_deg: float):
        self.mav = mav
        self.home = HomeFrame(home_lat_deg, home_lon_deg)
        self.clipped = 0           # fields clipped to their wire range (counted)

    def _int(self, value: float, bits: int = 32) -> int:
        """``value`` rounded into a signed ``bits``-bit field; counted when it had to be clipped
        (or was not finite), so a runaway world never stops the link with a struct.error."""
        hi = 2 ** (bits - 1) - 1
        if not math.isfinite(value) or abs(value) > hi:
            self.clipped += 1
            return 0 if math.isnan(value) else int(math.copysign(hi, value))
        return int(round(value))

    def _float(self, value: float) -> float:
        """``value`` for a float field: a finite value beyond float32's range is clipped to it
        and counted (struct would raise OverflowError); NaN and infinities pass as they are."""
        if abs(value) > FLT_MAX and math.isfinite(value):
            self.clipped += 1
            return math.copysign(FLT_MAX, value)
        return value

    def _floats(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """``_float`` of each; the common case (all in range) passes without a copy."""
        if all(abs(v) <= FLT_MAX or not math.isfinite(v) for v in values):
            return values
        return tuple(self._float(v) for v in values)

    def hil_sensor(self, imu: ImuSample, pressure_pa: float | None, depth_m: float,
                   temperature_c: float) -> bytes:
        """The tick marker; a non-fresh ``imu`` (no IMU reading this tick) goes with its IMU
        bits clear and zeros in their fields."""
        bits = IMU_BITS if imu.fresh else 0
        mx = my = mz = 0.0
        if imu.mag_gauss is not None:
            bits |= MAG_BITS
            mx, my, mz = imu.mag_gauss
        abs_hpa = 0.0
        if pressure_pa is not None:
            bits |= BARO_BITS
            abs_hpa = pressure_pa / 100.0
        accel, gyro = (imu.accel_mps2, imu.gyro_radps) if imu.fresh else (ZERO3, ZERO3)
        (ax, ay, az), (gx, gy, gz) = accel, gyro
        return encode(self.mav, HIL_SENSOR, int(round(imu.time_s * 1e6)),
                      *self._floats((ax, ay, az, gx, gy, gz, mx, my, mz, abs_hpa, 0.0, -depth_m,
                                  temperature_c)), bits, 0)

    def power(self, sample: PowerSample) -> bytes:
        """The power module as BATTERY_STATUS: voltages[0] mV, current cA, consumed mAh."""
        volts = [65535] * 10
        volts[0] = int(min(65534, max(0, round(sample.voltage_v * 1e3))))
        cur = int(min(32767, max(-32767, round(sample.current_a * 100.0))))
        return encode(self.mav, BATTERY_STATUS, 0, mavlink.MAV_BATTERY_FUNCTION_ALL,
                      mavlink.MAV_BATTERY_TYPE_LION, 32767, volts, cur,
                      int(min(2**31 - 1, max(0, sample.consumed_mah))), -1, -1,
                      *BATTERY_EXTENSIONS)

    def leak(self, wet: bool, time_s: float) -> bytes:
        """The leak detector as NAMED_VALUE_INT "LEAK": 1 wet, 0 dry."""
        msg = self.mav.named_value_int_encode(int(round(time_s * 1e3)) & 0xFFFFFFFF, b"LEAK",
                                              1 if wet else 0)
        return msg.pack(self.mav)

    def enclosure(self, sample: EnclosureSample, time_s: float) -> bytes:
        """The housing's barometer as SCALED_PRESSURE (hPa, cdegC)."""
        return encode(self.mav, SCALED_PRESSURE, int(round(time_s * 1e3)) & 0xFFFFFFFF,
                      self._float(sample.pressure_pa / 100.0), 0.0,
                      int(min(32767, max(-32767, round(sample.temperature_c * 100.0)))), 0)

    def position(self, fix: PositionFix, depth_m: float) -> bytes:
        t_us = int(round(fix.time_s * 1e6))
        if fix.source == "gps" and fix.sigma_m > 0.0:   # an exact (ideal) fix must not be
                                                        # quantised to HIL_GPS's 1e-7 deg
            lat, lon, _ = self.home.to_geodetic(fix.north_m, fix.east_m)
            eph_cm = min(65534, max(1, int(round(fix.sigma_m * 100))))
            return encode(self.mav, HIL_GPS, t_us, 3, self._int(lat * 1e7),
                          self._int(lon * 1e7), self._int(-depth_m * 1000), eph_cm, 65535,
                          65535, 0, 0, 0, 65535, 10, 0, 0)
        north, east, var = self._floats((fix.north_m, fix.east_m, fix.sigma_m * fix.sigma_m))
        return encode(self.mav, ODOMETRY, t_us, MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_FRD,
                      north, east, NAN, NAN4, NAN, NAN, NAN, NAN, NAN, NAN,
                      _cov21(var), NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100)

    def dvl(self, s: DvlVelocity) -> bytes:
        frame = MAV_FRAME_LOCAL_FRD if s.bottom_track else MAV_FRAME_BODY_FRD
        vx, vy, vz, var = self._floats((*s.velocity_mps, s.sigma_mps * s.sigma_mps))
        return encode(self.mav, ODOMETRY, int(round(s.time_s * 1e6)), frame, MAV_FRAME_BODY_FRD,
                      NAN, NAN, NAN, NAN4, vx, vy, vz, NAN, NAN, NAN, NAN21, _cov21(var),
                      0, mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100)

    def distance(self, s: RangeSample) -> bytes:
        """The DVL's range as DISTANCE_SENSOR (id 0, facing down)."""
        return encode(self.mav, DISTANCE_SENSOR, int(round(s.time_s * 1e3)) & 0xFFFFFFFF,
                      *distance_sensor_fields(s))

    def truth(self, time_s: float, eta, nu) -> bytes:
        """HIL_STATE_QUATERNION: attitude from yaw, position around home, NED velocity."""
        x, y, z, psi = eta
        lat, lon, _ = self.home.to_geodetic(x, y)
        c, s = math.cos(psi), math.sin(psi)
        vn, ve = c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]
        q = [math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)]
        return encode(self.mav, HIL_STATE_QUATERNION, int(round(time_s * 1e6)), q, 0.0, 0.0,
                      self._float(nu[3]), self._int(lat * 1e7), self._int(lon * 1e7),
                      self._int(-z * 1000), self._int(vn * 100, 16), self._int(ve * 100, 16),
                      self._int(nu[2] * 100, 16), 0, 0, 0, 0, 0)


def _cm(metres: float) -> int:
    """A distance in DISTANCE_SENSOR's uint16 centimetres (65535 is not a reading: clipped)."""
    return int(min(65534, max(0, round(metres * 100.0))))


def distance_sensor_fields(s: RangeSample) -> tuple:
    """DISTANCE_SENSOR's fields after time_boot_ms, for a downward range (id 0): the lockstep
    link's and the ground stations' message alike."""
    cov = (COVARIANCE_UNKNOWN if s.sigma_m is None
           else int(min(254, round((s.sigma_m * 100.0) ** 2))))
    return (_cm(s.min_distance_m), _cm(s.max_distance_m), _cm(s.distance_m),
            MAV_DISTANCE_SENSOR_ULTRASOUND, 0, MAV_SENSOR_ROTATION_PITCH_270, cov,
            0.0, 0.0, [0.0] * 4, 0)


def encode_bundle(enc: SensorEncoder, samples: list, depth_m: float) -> tuple[bytes, ImuSample]:
    """The tick's messages: fixes and DVL first, HIL_SENSOR (the tick marker) last."""
    out = []
    imu = None
    pressure = None
    for s in samples:
        if isinstance(s, ImuSample):       # one per tick: the IMU runs at the tick rate
            imu = s
        elif isinstance(s, PressureSample):
            pressure = s
        elif isinstance(s, PositionFix):
            out.append(enc.position(s, depth_m))
        elif isinstance(s, DvlVelocity):
            out.append(enc.dvl(s))
        elif isinstance(s, RangeSample):
            out.append(enc.distance(s))
    if imu is None:
        raise RuntimeError("no IMU sample at this tick: the IMU rate must equal the control rate")
    p_pa = pressure.abs_pressure_pa if pressure is not None else None
    temp = pressure.temperature_c if pressure is not None else 15.0
    d = depth_from_pressure(p_pa) if p_pa is not None else depth_m
    out.append(enc.hil_sensor(imu, p_pa, d, temp))
    return b"".join(out), imu


class SensorDecoder:
    """Sensor input (DESIGN 4.1): MAVLink sensor messages -> typed samples, the inverse of
    SensorEncoder (on the Pi the same messages come from the sensor board). Anything
    malformed (NaN, a frame we do not know) decodes to nothing and is counted in ``rejected``,
    never raised."""

    def __init__(self, home_lat_deg: float, home_lon_deg: float):
        self.home = HomeFrame(home_lat_deg, home_lon_deg)
        self.rejected = 0

    def _reject(self) -> list:
        self.rejected += 1
        return []

    def hil_sensor(self, m) -> list:
        """The tick's samples; without all IMU bits set the ImuSample still comes (it drives the
        tick) but ``fresh=False`` with zero gyro and accel (their fields hold no reading)."""
        t = m.time_usec * 1e-6
        fresh = m.fields_updated & IMU_BITS == IMU_BITS
        gyro = (m.xgyro, m.ygyro, m.zgyro) if fresh else ZERO3
        accel = (m.xacc, m.yacc, m.zacc) if fresh else ZERO3
        if not finite(*gyro, *accel):
            return self._reject()
        mag = None
        if m.fields_updated & MAG_BITS == MAG_BITS and finite(m.xmag, m.ymag, m.zmag):
            mag = (m.xmag, m.ymag, m.zmag)
        out: list = [ImuSample(t, gyro, accel, mag, fresh)]
        if m.fields_updated & ABS_PRESSURE_BIT:
            if finite(m.abs_pressure) and m.abs_pressure > 0:
                temp = m.temperature if m.fields_updated & TEMPERATURE_BIT and \
                    finite(m.temperature) else None
                out.append(DepthSample(t, depth_from_pressure(m.abs_pressure * 100.0),
                                       m.abs_pressure * 100.0, temp))
            else:
                self.rejected += 1
        return out

    def hil_gps(self, m) -> list:
        if m.fix_type < 3:
            return []
        north, east, _ = self.home.to_ned(m.lat * 1e-7, m.lon * 1e-7)
        sigma = m.eph / 100.0 if m.eph not in (0, 65535) else 2.5
        return [PositionFix(m.time_usec * 1e-6, north, east, sigma, "gps")]

    def odometry(self, m) -> list:
        t = m.time_usec * 1e-6
        if m.frame_id == MAV_FRAME_LOCAL_NED:
            sigma = math.sqrt(m.pose_covariance[0]) if finite(m.pose_covariance[0]) else 0.1
            if not finite(m.x, m.y):
                return self._reject()
            return [PositionFix(t, m.x, m.y, sigma, "usbl")]
        if m.frame_id in (MAV_FRAME_LOCAL_FRD, MAV_FRAME_BODY_FRD):
            if not finite(m.vx, m.vy, m.vz) or m.quality == -1:
                return self._reject()
            cov = m.velocity_covariance[0]
            sigma = math.sqrt(cov) if finite(cov) else 0.05
            return [DvlVelocity(t, (m.vx, m.vy, m.vz), m.frame_id == MAV_FRAME_LOCAL_FRD, sigma)]
        return self._reject()

    def decode(self, m) -> list:
        """Samples from one message (an empty list for messages that carry none)."""
        kind = m.get_type()
        if kind == "HIL_SENSOR":
            return self.hil_sensor(m)
        if kind == "HIL_GPS":
            return self.hil_gps(m)
        if kind == "ODOMETRY":
            return self.odometry(m)
        if kind == "BATTERY_STATUS":
            return self.battery_status(m)
        if kind == "DISTANCE_SENSOR":
            return self.distance_sensor(m)
        if kind == "SCALED_PRESSURE":
            if not finite(m.press_abs):
                return self._reject()
            return [EnclosureSample(m.press_abs * 100.0, m.temperature / 100.0)]
        if kind == "NAMED_VALUE_INT" and m.name == "LEAK":
            return [LeakSample(m.value != 0)]
        return []

    def battery_status(self, m) -> list:
        if m.voltages[0] == 65535:
            return self._reject()
        current = m.current_battery / 100.0 if m.current_battery != -1 else 0.0
        return [PowerSample(m.voltages[0] / 1e3, current, float(max(0, m.current_consumed)))]

    def distance_sensor(self, m) -> list:
        """A downward DISTANCE_SENSOR (the DVL's range); other orientations are not ours."""
        if m.orientation != MAV_SENSOR_ROTATION_PITCH_270:
            return self._reject()
        sigma = None if m.covariance == COVARIANCE_UNKNOWN else math.sqrt(m.covariance) / 100.0
        return [RangeSample(m.time_boot_ms * 1e-3, m.current_distance / 100.0,
                            m.min_distance / 100.0, m.max_distance / 100.0, sigma)]
