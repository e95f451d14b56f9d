"""Typed messages between the pipeline stages (DESIGN section 4).

Vectors are plain 4-tuples in the model's order [x, y, z, psi] / [u, v, w, r]: the stages run
at up to 1 kHz in pure Python, and tuples of floats are the cheapest immutable vectors there.

Compiled with the stages that build and read them (config/compiled.py): their fields are then
native slots, read without a lookup. Each spells out its ``__init__``, which compiles to native
code (the one ``@dataclass`` would generate is Python, run for every sample); ``@dataclass``
still gives equality and repr. Keep an ``__init__`` in step with its fields.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

Vec4 = tuple[float, float, float, float]
ZERO4: Vec4 = (0.0, 0.0, 0.0, 0.0)


@dataclass(slots=True)
class Reference:
    """Desired pose and its first two time derivatives in NED (m, rad; m/s, rad/s; m/s^2, rad/s^2)."""

    eta_d: Vec4
    deta_d: Vec4
    ddeta_d: Vec4

    def __init__(self, eta_d: Vec4, deta_d: Vec4, ddeta_d: Vec4) -> None:
        self.eta_d = eta_d
        self.deta_d = deta_d
        self.ddeta_d = ddeta_d


# The references a scenario's ``reference`` may name (the scenario schema's list; the guidance
# builds them: autopilot.guidance.trajectory.make_reference).
REFERENCE_NAMES = ("helix", "comb", "hold")


@dataclass(slots=True)
class VehicleState:
    """Measured or estimated state: pose eta (NED), body velocity over ground nu, and through
    the water nu_r (their difference is the current seen in the body frame)."""

    eta: Vec4
    nu: Vec4
    nu_r: Vec4

    def __init__(self, eta: Vec4, nu: Vec4, nu_r: Vec4) -> None:
        self.eta = eta
        self.nu = nu
        self.nu_r = nu_r


# ---------------------------------------------------------------- sensor input (DESIGN 4.1)
# Decoded from MAVLink (SITL) or drivers (the Pi). Body frame FRD, NED, SI units; time_s is the
# sensor's own time (the lockstep clock), never the wall clock.

Vec3 = tuple[float, float, float]


@dataclass(slots=True)
class ImuSample:
    time_s: float
    gyro_radps: Vec3                  # body rates p, q, r
    accel_mps2: Vec3                  # specific force (gravity included: at rest (0, 0, -9.81))
    mag_gauss: Vec3 | None = None     # body-frame field; None when not updated in this sample
    fresh: bool = True                # False: the tick came without an IMU reading (gyro and
                                      # accel hold nothing; HIL_SENSOR's IMU bits were clear)

    def __init__(self, time_s: float, gyro_radps: Vec3, accel_mps2: Vec3,
                 mag_gauss: Vec3 | None = None, fresh: bool = True) -> None:
        self.time_s = time_s
        self.gyro_radps = gyro_radps
        self.accel_mps2 = accel_mps2
        self.mag_gauss = mag_gauss
        self.fresh = fresh


@dataclass(slots=True)
class DepthSample:
    time_s: float
    depth_m: float                    # positive down, from absolute pressure (DESIGN 2)
    abs_pressure_pa: float | None = None   # the sensor's reading, when the link carries it
    temperature_c: float | None = None     # the water's, from the depth sensor

    def __init__(self, time_s: float, depth_m: float, abs_pressure_pa: float | None = None,
                 temperature_c: float | None = None) -> None:
        self.time_s = time_s
        self.depth_m = depth_m
        self.abs_pressure_pa = abs_pressure_pa
        self.temperature_c = temperature_c


@dataclass(slots=True)
class PowerSample:
    """The power module's reading (the sensor board's on the vehicle; the SITL's on the lockstep
    link as BATTERY_STATUS, docs/sitl_protocol.md): pack voltage, current, charge consumed."""

    voltage_v: float
    current_a: float
    consumed_mah: float

    def __init__(self, voltage_v: float, current_a: float, consumed_mah: float) -> None:
        self.voltage_v = voltage_v
        self.current_a = current_a
        self.consumed_mah = consumed_mah


@dataclass(slots=True)
class EnclosureSample:
    """Inside the electronics housing (the sensor board's barometer; the SITL's
    SCALED_PRESSURE): for FS_TEMP_* and FS_PRESS_*."""

    pressure_pa: float
    temperature_c: float

    def __init__(self, pressure_pa: float, temperature_c: float) -> None:
        self.pressure_pa = pressure_pa
        self.temperature_c = temperature_c


@dataclass(slots=True)
class LeakSample:
    """The leak detector (the sensor board's probes; the SITL's NAMED_VALUE_INT "LEAK")."""

    wet: bool

    def __init__(self, wet: bool) -> None:
        self.wet = wet


@dataclass(slots=True)
class PressureSample:
    """What a pressure sensor gives (the SITL's, or one on the sensor board): HIL_SENSOR carries
    it, the decoder turns it into a DepthSample."""

    time_s: float
    abs_pressure_pa: float      # absolute: atmosphere plus water column
    temperature_c: float

    def __init__(self, time_s: float, abs_pressure_pa: float, temperature_c: float) -> None:
        self.time_s = time_s
        self.abs_pressure_pa = abs_pressure_pa
        self.temperature_c = temperature_c


@dataclass(slots=True)
class PositionFix:
    """Horizontal position in the local NED frame around home (GPS near the surface, or an
    acoustic fix such as USBL at depth)."""

    time_s: float
    north_m: float
    east_m: float
    sigma_m: float                    # 1-sigma horizontal accuracy
    source: str = "gps"               # "gps" | "usbl"

    def __init__(self, time_s: float, north_m: float, east_m: float, sigma_m: float,
                 source: str = "gps") -> None:
        self.time_s = time_s
        self.north_m = north_m
        self.east_m = east_m
        self.sigma_m = sigma_m
        self.source = source


@dataclass(slots=True)
class DvlVelocity:
    """Body-frame velocity from a DVL: over the ground (bottom track) or through the water
    (water track: the paper's nu_r, Sec. 3.4)."""

    time_s: float
    velocity_mps: Vec3
    bottom_track: bool                # True: over ground; False: relative to the water
    sigma_mps: float

    def __init__(self, time_s: float, velocity_mps: Vec3, bottom_track: bool,
                 sigma_mps: float) -> None:
        self.time_s = time_s
        self.velocity_mps = velocity_mps
        self.bottom_track = bottom_track
        self.sigma_mps = sigma_mps


@dataclass(slots=True)
class RangeSample:
    """The DVL's range to the bottom (its altitude above the seabed), as a downward rangefinder
    reports it (DISTANCE_SENSOR, orientation PITCH_270): only while the DVL has bottom lock."""

    time_s: float
    distance_m: float
    min_distance_m: float             # the sensor's measuring range
    max_distance_m: float
    sigma_m: float | None = None      # 1-sigma; None: unknown (DISTANCE_SENSOR covariance 255)

    def __init__(self, time_s: float, distance_m: float, min_distance_m: float,
                 max_distance_m: float, sigma_m: float | None = None) -> None:
        self.time_s = time_s
        self.distance_m = distance_m
        self.min_distance_m = min_distance_m
        self.max_distance_m = max_distance_m
        self.sigma_m = sigma_m


@dataclass(slots=True)
class Estimate:
    """Estimator output: the state the controller sees, the current, and the uncertainty."""

    time_s: float
    state: VehicleState
    current_ned: Vec3                 # v_c estimate (m/s)
    position_sigma_m: float           # 1-sigma horizontal position uncertainty
    heading_sigma_rad: float
    position_valid: bool              # False once dead reckoning has drifted past its limit
    # Innovation test ratios of the last velocity (DVL) and compass samples: |innovation| over
    # the gate (gate sigma x its predicted sigma), 1.0 at the gate, where a sample is no longer
    # fused (ArduPilot's EKF "variances", which FS_EKF_THRESH is compared with).
    velocity_ratio: float = 0.0
    compass_ratio: float = 0.0

    def __init__(self, time_s: float, state: VehicleState, current_ned: Vec3,
                 position_sigma_m: float, heading_sigma_rad: float, position_valid: bool,
                 velocity_ratio: float = 0.0, compass_ratio: float = 0.0) -> None:
        self.time_s = time_s
        self.state = state
        self.current_ned = current_ned
        self.position_sigma_m = position_sigma_m
        self.heading_sigma_rad = heading_sigma_rad
        self.position_valid = position_valid
        self.velocity_ratio = velocity_ratio
        self.compass_ratio = compass_ratio


# ---------------------------------------------------------------- thruster feedback (DESIGN 4.6)

@dataclass(slots=True)
class ThrusterReport:
    """What an output driver last heard from one thruster's ESC (CAN esc.Status, or the serial
    board's STATUS), in the thruster order of the frame file. ``last_seen_s`` is on the
    autopilot's clock (the sensor time); None: never heard."""

    thruster: int
    last_seen_s: float | None
    faulted: bool = False             # the ESC reports a fault (error count rising, fault bits)
    rpm: float = 0.0
    voltage_v: float = 0.0
    current_a: float = 0.0
    temperature_c: float | None = None
    error_count: int = 0

    def __init__(self, thruster: int, last_seen_s: float | None, faulted: bool = False,
                 rpm: float = 0.0, voltage_v: float = 0.0, current_a: float = 0.0,
                 temperature_c: float | None = None, error_count: int = 0) -> None:
        self.thruster = thruster
        self.last_seen_s = last_seen_s
        self.faulted = faulted
        self.rpm = rpm
        self.voltage_v = voltage_v
        self.current_a = current_a
        self.temperature_c = temperature_c
        self.error_count = error_count


# ---------------------------------------------------------------- vehicle core -> guidance
class Mode(IntEnum):
    """ArduSub custom modes (ArduSub/mode.h)."""

    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    SURFACE = 9
    POSHOLD = 16
    MANUAL = 19
