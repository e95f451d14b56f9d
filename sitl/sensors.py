"""Simulated sensors (DESIGN section 6): true state in, noisy timestamped samples out.

Each physics step the SITL hands ``SensorSuite.sample`` a ``Truth``; every sensor that is due at
``truth.time_s`` appends its sample. Sensors tick on their own grid t_k = k / rate_hz (s, from
t = 0; a tick counts as reached within ``TICK_EPS_S``, so 1 kHz physics with a 200 Hz IMU
samples exactly every 5th step); a sensor whose rate is None samples on every call (the ideal
suite). Times only move forward; after a gap longer than a period a sensor samples once and
rejoins its grid (no burst of catch-up samples).

Models (body frame FRD, NED, roll = pitch = 0 in this 4-DOF world):

- IMU: gyro = (0, 0, r) + noise + bias; accel = specific force R(psi)^T (a_ned - g_ned) + noise
  + bias with g_ned = (0, 0, g), so at rest (0, 0, -g); white noise from densities,
  sigma_d = density / sqrt(1 / rate_hz) (DESIGN 6); biases start at a random turn-on value
  and random-walk (b += walk sqrt(dt) n per sample). Magnetometer: the Earth field
  ``magnetic_field_ned_gauss`` rotated by yaw, plus a fixed hard-iron offset and noise, at its
  own (lower) rate inside the IMU samples (``mag_gauss`` None in between); with no east
  component, psi = atan2(-m_y, m_x).
- Depth: absolute pressure p = p_atm + rho g z (DESIGN 2) + bias + noise, as a PressureSample
  (what HIL_SENSOR carries) and the matching DepthSample (for in-process use: take one or
  the other, both describe the same reading).
- GPS: PositionFix(source='gps') only while z < surface_depth_m (unless at_depth); USBL:
  PositionFix(source='usbl') at any depth. White noise of sigma_m on north and on east.
- DVL: bottom track nu[0:3] + noise (over ground; valid unless an altitude limit is configured
  and exceeded), water track nu_r[0:3] + noise (through the water, the paper's nu_r). Over a
  seabed (``seabed_depth_m`` set) the bottom track also ranges the bottom: altitude
  seabed - z + noise, a RangeSample at the bottom-track rate while it has lock.

Every sensor draws from its own stream ``default_rng((seed, stream))``, so switching one sensor
on or off leaves the others' noise unchanged; noise is pre-drawn in blocks (``.tolist()``)
because this runs at 1 kHz in pure Python.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Union

import numpy as np

from autopilot.messages import (DepthSample, DvlVelocity, ImuSample, PositionFix, PressureSample,
                                RangeSample, Vec3, Vec4)
from config.loader import ConfigError, Section, open_config

SETTING: Final = "a sensor setting"     # what an unknown key in a sensor file is not
TICK_EPS_S: Final = 1e-6  # a tick counts as reached this early: absorbs float drift in time_s



# ---------------------------------------------------------------- data in and out

class Truth:
    """The true state at one physics step (SI units). A plain class: built at every sample,
    and a compiled ``__init__`` is native where a dataclass's is generated Python."""

    def __init__(self, time_s: float, eta: Vec4, nu: Vec4, nu_r: Vec4, accel_ned: Vec3,
                 current_ned: Vec3):
        self.time_s = time_s              # simulation (lockstep) time
        self.eta = eta                    # x, y, z (m, NED; z = depth), psi (rad)
        self.nu = nu                      # body velocity over ground u, v, w (m/s), r (rad/s)
        self.nu_r = nu_r                  # body velocity through the water (same units)
        self.accel_ned = accel_ned        # acceleration over ground, NED (m/s^2), no gravity
        self.current_ned = current_ned    # water velocity, NED (m/s): for logs; models use nu


Sample = Union[ImuSample, PressureSample, DepthSample, PositionFix, DvlVelocity, RangeSample]


# ---------------------------------------------------------------- configuration

@dataclass(frozen=True)
class EnvironmentConfig:
    water_density_kgm3: float
    gravity_mps2: float
    atmospheric_pressure_pa: float
    water_temperature_c: float
    magnetic_field_ned_gauss: Vec3


@dataclass(frozen=True)
class ImuConfig:
    rate_hz: float | None                   # None: every call
    gyro_noise_density_radps_rthz: float
    gyro_turn_on_bias_sigma_radps: float
    gyro_bias_walk_radps_rts: float         # rad/s per sqrt(s)
    accel_noise_density_mps2_rthz: float
    accel_turn_on_bias_sigma_mps2: float
    accel_bias_walk_mps2_rts: float         # m/s^2 per sqrt(s)
    mag_rate_hz: float | None
    mag_noise_gauss: float
    mag_bias_gauss: Vec3


@dataclass(frozen=True)
class DepthConfig:
    rate_hz: float | None
    noise_pa: float
    bias_pa: float


@dataclass(frozen=True)
class FixConfig:
    enabled: bool
    rate_hz: float | None
    sigma_m: float                          # per horizontal axis
    surface_depth_m: float | None = None    # fix only while z < this; None: at any depth


@dataclass(frozen=True)
class DvlTrackConfig:
    enabled: bool
    rate_hz: float | None
    sigma_mps: float                        # per axis
    max_altitude_m: float | None = None     # bottom lock lost above this altitude ...
    seabed_depth_m: float | None = None     # ... over a flat seabed at this depth
    altitude_sigma_m: float = 0.0           # the range to that seabed (bottom track only)


@dataclass(frozen=True)
class SensorConfig:
    ideal: bool
    environment: EnvironmentConfig
    imu: ImuConfig
    depth: DepthConfig
    gps: FixConfig
    usbl: FixConfig
    dvl_bottom: DvlTrackConfig
    dvl_water: DvlTrackConfig

    @classmethod
    def from_section(cls, sec: Section, imu_rate_hz: float | None = None) -> "SensorConfig":
        """Validate a sensors mapping (``config/sensors/*.yaml``). ``imu_rate_hz`` overrides the
        IMU rate (the SITL ties it to the control rate), in the ideal suite too."""
        if imu_rate_hz is not None and not imu_rate_hz > 0.0:
            raise ValueError(f"imu_rate_hz override must be > 0, got {imu_rate_hz}")
        ideal = sec.boolean("ideal", False)
        if ideal:
            sec.only(("ideal", "environment"), f"{SETTING} in an ideal suite")
            return _ideal_config(_environment(sec.section("environment")), imu_rate_hz)
        sec.only(("ideal", "environment", "imu", "depth", "gps", "usbl", "dvl"), SETTING)
        dvl = sec.section("dvl")
        dvl.only(("bottom_track", "water_track"), SETTING)
        return cls(ideal=False, environment=_environment(sec.section("environment")),
                   imu=_imu(sec.section("imu"), imu_rate_hz), depth=_depth(sec.section("depth")),
                   gps=_gps(sec.section("gps")), usbl=_usbl(sec.section("usbl")),
                   dvl_bottom=_dvl_track(dvl.section("bottom_track"), bottom=True),
                   dvl_water=_dvl_track(dvl.section("water_track"), bottom=False))


def _rate(sec: Section) -> float:
    return sec.number("rate_hz", positive=True)


def _environment(sec: Section) -> EnvironmentConfig:
    sec.only(("water_density_kgm3", "gravity_mps2", "atmospheric_pressure_pa",
              "water_temperature_c", "magnetic_field_ned_gauss"), SETTING)
    field = sec.vector("magnetic_field_ned_gauss", 3)
    if math.hypot(field[0], field[1]) <= 0.0:
        raise sec.fail("magnetic_field_ned_gauss", "needs a horizontal part to give a heading")
    return EnvironmentConfig(
        water_density_kgm3=sec.number("water_density_kgm3", positive=True),
        gravity_mps2=sec.number("gravity_mps2", positive=True),
        atmospheric_pressure_pa=sec.number("atmospheric_pressure_pa", minimum=0.0),
        water_temperature_c=sec.number("water_temperature_c", minimum=-5.0, maximum=50.0),
        magnetic_field_ned_gauss=field)  # type: ignore[arg-type]


def _imu(sec: Section, rate_override: float | None) -> ImuConfig:
    sec.only(("rate_hz", "gyro", "accel", "mag"), SETTING)
    gyro, accel, mag = sec.section("gyro"), sec.section("accel"), sec.section("mag")
    gyro.only(("noise_density_radps_rthz", "turn_on_bias_sigma_radps", "bias_walk_radps_rts"),
              SETTING)
    accel.only(("noise_density_mps2_rthz", "turn_on_bias_sigma_mps2", "bias_walk_mps2_rts"),
               SETTING)
    mag.only(("rate_hz", "noise_gauss", "bias_gauss"), SETTING)
    rate = _rate(sec)
    return ImuConfig(
        rate_hz=rate if rate_override is None else rate_override,
        gyro_noise_density_radps_rthz=gyro.number("noise_density_radps_rthz", minimum=0.0),
        gyro_turn_on_bias_sigma_radps=gyro.number("turn_on_bias_sigma_radps", minimum=0.0),
        gyro_bias_walk_radps_rts=gyro.number("bias_walk_radps_rts", minimum=0.0),
        accel_noise_density_mps2_rthz=accel.number("noise_density_mps2_rthz", minimum=0.0),
        accel_turn_on_bias_sigma_mps2=accel.number("turn_on_bias_sigma_mps2", minimum=0.0),
        accel_bias_walk_mps2_rts=accel.number("bias_walk_mps2_rts", minimum=0.0),
        mag_rate_hz=_rate(mag),
        mag_noise_gauss=mag.number("noise_gauss", minimum=0.0),
        mag_bias_gauss=mag.vector("bias_gauss", 3))  # type: ignore[arg-type]


def _depth(sec: Section) -> DepthConfig:
    sec.only(("rate_hz", "noise_pa", "bias_pa"), SETTING)
    return DepthConfig(rate_hz=_rate(sec), noise_pa=sec.number("noise_pa", minimum=0.0),
                       bias_pa=sec.number("bias_pa"))


def _gps(sec: Section) -> FixConfig:
    sec.only(("enabled", "rate_hz", "sigma_m", "surface_depth_m", "at_depth"), SETTING)
    surface = sec.number("surface_depth_m", minimum=0.0)
    return FixConfig(enabled=sec.boolean("enabled"), rate_hz=_rate(sec),
                     sigma_m=sec.number("sigma_m", minimum=0.0),
                     surface_depth_m=None if sec.boolean("at_depth") else surface)


def _usbl(sec: Section) -> FixConfig:
    sec.only(("enabled", "rate_hz", "sigma_m"), SETTING)
    return FixConfig(enabled=sec.boolean("enabled"), rate_hz=_rate(sec),
                     sigma_m=sec.number("sigma_m", minimum=0.0))


def _dvl_track(sec: Section, bottom: bool) -> DvlTrackConfig:
    keys = ("enabled", "rate_hz", "sigma_mps")
    sec.only(keys + ("max_altitude_m", "seabed_depth_m", "altitude_sigma_m") if bottom else keys,
             SETTING)
    altitude = sec.number("max_altitude_m", positive=True) if bottom and sec.has(
        "max_altitude_m") else None
    seabed = sec.number("seabed_depth_m", positive=True) if bottom and sec.has(
        "seabed_depth_m") else None
    if (altitude is None) != (seabed is None):
        raise sec.fail("max_altitude_m", "and seabed_depth_m go together: set both or neither")
    return DvlTrackConfig(enabled=sec.boolean("enabled"), rate_hz=_rate(sec),
                          sigma_mps=sec.number("sigma_mps", minimum=0.0),
                          max_altitude_m=altitude, seabed_depth_m=seabed,
                          altitude_sigma_m=sec.number("altitude_sigma_m", minimum=0.0)
                          if bottom else 0.0)


def _ideal_config(env: EnvironmentConfig, imu_rate_hz: float | None) -> SensorConfig:
    """Exact sensors on every call and a fix at any depth: the paper's perfect measurement."""
    return SensorConfig(
        ideal=True, environment=env,
        imu=ImuConfig(imu_rate_hz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, None, 0.0, (0.0, 0.0, 0.0)),
        depth=DepthConfig(None, 0.0, 0.0),
        gps=FixConfig(True, None, 0.0, None), usbl=FixConfig(False, None, 0.0),
        dvl_bottom=DvlTrackConfig(True, None, 0.0), dvl_water=DvlTrackConfig(True, None, 0.0))


# ---------------------------------------------------------------- building blocks

class _Normals:
    """Rows of ``len(scales)`` independent normals, column j scaled by scales[j], drawn in blocks
    (numpy per block, plain lists per row). All-zero scales draw nothing: exact outputs."""

    _BLOCK = 1024

    def __init__(self, rng: np.random.Generator, scales: tuple[float, ...]):
        self._rng = rng
        self._scales = np.asarray(scales, dtype=float)
        self._zero = [0.0] * len(scales) if not any(scales) else None
        self._rows: list = []
        self._k = 0

    def row(self) -> list[float]:
        if self._zero is not None:
            return self._zero
        if self._k == len(self._rows):
            block = self._rng.standard_normal((self._BLOCK, len(self._scales))) * self._scales
            self._rows = block.tolist()
            self._k = 0
        self._k += 1
        return self._rows[self._k - 1]


class _Sensor:
    """A sensor's clock: due once ``time_s >= due_s``; ``fire`` samples and moves the clock on."""

    def __init__(self, rate_hz: float | None):
        self.period_s = 0.0 if rate_hz is None else 1.0 / rate_hz
        self._k = 0
        self.due_s = -math.inf if rate_hz is None else -TICK_EPS_S

    def _tick(self, t: float) -> None:
        # Next grid point after t: k / rate, counted in integers so that no error accumulates.
        p = self.period_s
        if p == 0.0:
            return
        k = self._k + 1
        if t + TICK_EPS_S >= k * p:          # a gap of more than a period: rejoin the grid
            k = math.floor((t + TICK_EPS_S) / p) + 1
        self._k = k
        self.due_s = k * p - TICK_EPS_S

    def fire(self, truth: Truth, out: list) -> None:
        raise NotImplementedError


class _Imu(_Sensor):
    def __init__(self, cfg: ImuConfig, env: EnvironmentConfig, rng: np.random.Generator,
                 mag_rng: np.random.Generator):
        super().__init__(cfg.rate_hz)
        root_dt = math.sqrt(self.period_s)
        # Discrete white noise from densities; bias walk steps of walk * sqrt(dt).
        sg = cfg.gyro_noise_density_radps_rthz / root_dt if root_dt else 0.0
        sa = cfg.accel_noise_density_mps2_rthz / root_dt if root_dt else 0.0
        wg, wa = cfg.gyro_bias_walk_radps_rts * root_dt, cfg.accel_bias_walk_mps2_rts * root_dt
        if not root_dt and (sg or sa or wg or wa):
            raise ConfigError("IMU noise needs a rate: rate None is for the ideal suite only")
        bg = rng.standard_normal(3) * cfg.gyro_turn_on_bias_sigma_radps
        ba = rng.standard_normal(3) * cfg.accel_turn_on_bias_sigma_mps2
        self._bias_g: Vec3 = tuple(bg.tolist())  # type: ignore[assignment]
        self._bias_a: Vec3 = tuple(ba.tolist())  # type: ignore[assignment]
        self._noise = _Normals(rng, (sg,) * 3 + (sa,) * 3 + (wg,) * 3 + (wa,) * 3)
        self._g = env.gravity_mps2
        self._field = env.magnetic_field_ned_gauss
        self._mag = _Sensor(cfg.mag_rate_hz)
        self._mag_noise = _Normals(mag_rng, (cfg.mag_noise_gauss,) * 3)
        self._mag_bias = cfg.mag_bias_gauss

    @property
    def bias(self) -> tuple[Vec3, Vec3]:
        """Current (gyro rad/s, accel m/s^2) biases: for tests and logs, never for the autopilot."""
        return self._bias_g, self._bias_a

    def fire(self, truth: Truth, out: list) -> None:
        t = truth.time_s
        self._tick(t)
        n = self._noise.row()
        psi = truth.eta[3]
        c, s = math.cos(psi), math.sin(psi)
        ax, ay, az = truth.accel_ned
        bg, ba = self._bias_g, self._bias_a
        gyro = (n[0] + bg[0], n[1] + bg[1], truth.nu[3] + n[2] + bg[2])
        accel = (c * ax + s * ay + n[3] + ba[0], -s * ax + c * ay + n[4] + ba[1],
                 az - self._g + n[5] + ba[2])
        # The bias walks after this sample: sample k carries b_k.
        self._bias_g = (bg[0] + n[6], bg[1] + n[7], bg[2] + n[8])
        self._bias_a = (ba[0] + n[9], ba[1] + n[10], ba[2] + n[11])
        mag = None
        if t >= self._mag.due_s:
            self._mag._tick(t)
            m = self._mag_noise.row()
            fn, fe, fd = self._field
            hb = self._mag_bias
            mag = (c * fn + s * fe + m[0] + hb[0], -s * fn + c * fe + m[1] + hb[1],
                   fd + m[2] + hb[2])
        out.append(ImuSample(t, gyro, accel, mag))


class _Depth(_Sensor):
    def __init__(self, cfg: DepthConfig, env: EnvironmentConfig, rng: np.random.Generator):
        super().__init__(cfg.rate_hz)
        self._rho_g = env.water_density_kgm3 * env.gravity_mps2
        self._p_atm = env.atmospheric_pressure_pa
        self._temp = env.water_temperature_c
        self._bias = cfg.bias_pa
        self._noise = _Normals(rng, (cfg.noise_pa,))

    def fire(self, truth: Truth, out: list) -> None:
        t = truth.time_s
        self._tick(t)
        z = truth.eta[2]
        error_pa = self._bias + self._noise.row()[0]
        out.append(PressureSample(t, self._p_atm + self._rho_g * z + error_pa, self._temp))
        # Same reading as depth; z + error / (rho g) keeps an exact sensor exact (no round trip).
        out.append(DepthSample(t, z + error_pa / self._rho_g))


class _Fix(_Sensor):
    def __init__(self, cfg: FixConfig, source: str, rng: np.random.Generator):
        super().__init__(cfg.rate_hz)
        self._sigma = cfg.sigma_m
        self._surface = math.inf if cfg.surface_depth_m is None else cfg.surface_depth_m
        self._source = source
        self._noise = _Normals(rng, (cfg.sigma_m,) * 2)

    def fire(self, truth: Truth, out: list) -> None:
        t = truth.time_s
        self._tick(t)                         # the tick passes even without a fix
        eta = truth.eta
        if eta[2] < self._surface:
            n = self._noise.row()
            out.append(PositionFix(t, eta[0] + n[0], eta[1] + n[1], self._sigma, self._source))


class _DvlTrack(_Sensor):
    def __init__(self, cfg: DvlTrackConfig, bottom: bool, rng: np.random.Generator):
        super().__init__(cfg.rate_hz)
        self._bottom = bottom
        self._sigma = cfg.sigma_mps
        # Bottom lock while z >= seabed - max_altitude (altitude = seabed - z <= max).
        self._min_depth = (-math.inf if cfg.max_altitude_m is None
                           else cfg.seabed_depth_m - cfg.max_altitude_m)  # type: ignore[operator]
        self._noise = _Normals(rng, (cfg.sigma_mps,) * 3)

    def fire(self, truth: Truth, out: list) -> None:
        t = truth.time_s
        self._tick(t)
        if truth.eta[2] >= self._min_depth:
            v = truth.nu if self._bottom else truth.nu_r
            n = self._noise.row()
            out.append(DvlVelocity(t, (v[0] + n[0], v[1] + n[1], v[2] + n[2]), self._bottom,
                                   self._sigma))


class _DvlRange(_Sensor):
    """The bottom track's range to a flat seabed: its altitude, under the same lock rule."""

    MIN_DISTANCE_M = 0.0      # the DVL ranges down to the seabed (the scenario sets no floor)

    def __init__(self, cfg: DvlTrackConfig, rng: np.random.Generator):
        super().__init__(cfg.rate_hz)
        self._seabed_m: float = cfg.seabed_depth_m                 # type: ignore[assignment]
        self._max_m: float = cfg.max_altitude_m                    # type: ignore[assignment]
        self._min_depth = self._seabed_m - self._max_m             # as _DvlTrack: lock alike
        self._sigma = cfg.altitude_sigma_m
        self._noise = _Normals(rng, (cfg.altitude_sigma_m,))

    def fire(self, truth: Truth, out: list) -> None:
        t = truth.time_s
        self._tick(t)
        z = truth.eta[2]
        if z >= self._min_depth:
            # Never negative: the plant has no seabed to stop the vehicle going through it.
            distance_m = max(0.0, self._seabed_m - z + self._noise.row()[0])
            out.append(RangeSample(t, distance_m, self.MIN_DISTANCE_M, self._max_m, self._sigma))


# ---------------------------------------------------------------- the suite

# Fixed noise stream per sensor: stable when other sensors are switched on or off.
_STREAMS: Final = {"imu": 1, "mag": 2, "depth": 3, "gps": 4, "usbl": 5, "dvl_bottom": 6,
                   "dvl_water": 7, "dvl_range": 8}


class SensorSuite:
    """All sensors of one run: ``sample(truth)`` returns the samples due at truth.time_s, in the
    order IMU, pressure, depth, GPS, USBL, DVL bottom track, DVL water track, DVL range."""

    def __init__(self, cfg: SensorConfig, seed: int = 0):
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"sensor seed must be an integer >= 0, got {seed!r}")
        self.cfg = cfg
        self.seed = seed

        def rng(name: str) -> np.random.Generator:
            return np.random.default_rng((seed, _STREAMS[name]))

        env = cfg.environment
        self.imu = _Imu(cfg.imu, env, rng("imu"), rng("mag"))
        sensors: list[_Sensor] = [self.imu, _Depth(cfg.depth, env, rng("depth"))]
        if cfg.gps.enabled:
            sensors.append(_Fix(cfg.gps, "gps", rng("gps")))
        if cfg.usbl.enabled:
            sensors.append(_Fix(cfg.usbl, "usbl", rng("usbl")))
        if cfg.dvl_bottom.enabled:
            sensors.append(_DvlTrack(cfg.dvl_bottom, True, rng("dvl_bottom")))
        if cfg.dvl_water.enabled:
            sensors.append(_DvlTrack(cfg.dvl_water, False, rng("dvl_water")))
        if cfg.dvl_bottom.enabled and cfg.dvl_bottom.seabed_depth_m is not None:
            sensors.append(_DvlRange(cfg.dvl_bottom, rng("dvl_range")))
        self._sensors = tuple(sensors)
        self.next_due_s = min(s.due_s for s in self._sensors)   # World skips truth until then

    @classmethod
    def from_config(cls, section: Section, seed: int = 0,
                    imu_rate_hz: float | None = None) -> "SensorSuite":
        """From a validated sensors mapping; ``imu_rate_hz`` overrides the IMU rate (Hz)."""
        return cls(SensorConfig.from_section(section, imu_rate_hz), seed)

    @classmethod
    def load(cls, name: str = "realistic", seed: int = 0,
             imu_rate_hz: float | None = None) -> "SensorSuite":
        """From ``config/sensors/<name>.yaml`` (or a YAML path)."""
        return cls.from_config(open_config("sensors", name), seed, imu_rate_hz)

    def sample(self, truth: Truth) -> list[Sample]:
        """The samples due at ``truth.time_s`` (often none), each stamped with that time."""
        out: list[Sample] = []
        t = truth.time_s
        for sensor in self._sensors:
            if t >= sensor.due_s:
                sensor.fire(truth, out)
        self.next_due_s = min(sensor.due_s for sensor in self._sensors)
        return out
