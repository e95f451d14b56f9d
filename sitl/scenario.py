"""Scenarios (``config/scenarios/<name>.yaml``): the simulated world of one run, validated at load."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from autopilot.messages import REFERENCE_NAMES
from autopilot.model import COEFFICIENTS, Vec4
from config.loader import ConfigError, Section
from config.scenario_keys import open_scenario
from sitl.battery import BatteryConfig
from sitl.environment import CurrentConfig, Disturbance

REFERENCES = REFERENCE_NAMES + ("none",)
FAULT_KINDS = ("silent", "fault", "stuck")

# What the plant can integrate and the lockstep wire carry (HIL_STATE_QUATERNION's velocities
# are int16 cm/s): the strongest tidal streams run at about 5 m/s.
MAX_CURRENT_MPS = 20.0
MAX_DISTURBANCE = 1.0e4             # N (surge, sway, heave) and N m (yaw)
MAX_SPEED_MPS = 50.0                # initial velocities
MIN_DT_S = 1.0e-5                   # physics at 100 kHz at most
MIN_CONTROL_RATE_HZ = 1.0           # a lockstep tick of a second at most


@dataclass(frozen=True)
class ThrusterFault:
    """At ``at_s`` thruster ``thruster`` (frame order) fails: ``silent`` (its ESC dies: no thrust,
    no status) or ``fault`` (its ESC stops driving and reports errors), both needing CAN or
    serial thrusters (HIL has no ESC to fail); or ``stuck``: it keeps driving ``command``
    (-1..1) whatever it is sent, on any thruster path (a jammed ESC or a fouled propeller
    held by the plant)."""

    thruster: int
    at_s: float
    kind: str
    command: float = 0.0


@dataclass(frozen=True)
class Scenario:
    name: str
    vehicle: str
    gains: str
    dt_s: float
    duration_s: float
    seed: int
    reference: str
    eta0: Vec4
    nu_r0: Vec4
    current: CurrentConfig
    disturbance: Disturbance
    tau_limit: Vec4 | None = None
    mismatch: dict = field(default_factory=dict)
    sweep_mps: tuple[float, ...] = ()
    # The two-process SITL (issue 3): actuation, sensors, and what the autopilot runs.
    frame: str = "direct4"
    sensors: str = "ideal"
    control_rate_hz: float = 1000.0
    controller: str = "OSMC"
    home_lat_deg: float = 0.0
    home_lon_deg: float = 0.0
    hold_eta: Vec4 | None = None      # the point a "hold" reference keeps
    sensor_overrides: dict = field(default_factory=dict)   # merged over config/sensors/<sensors>
    speedup: str = "max"              # rov-sitl's pace unless --speedup says otherwise
    surface: bool = False             # model the water surface (the paper's runs do not)
    thruster_faults: tuple[ThrusterFault, ...] = ()
    battery: BatteryConfig = field(default_factory=BatteryConfig)   # CAN / serial feedback
    faults: tuple["Fault", ...] = ()  # issue 11: time-stamped faults (the block below)

    def with_current_step(self, index: int, speed_mps: float) -> "Scenario":
        """A copy whose ``index``-th scheduled current step has the given speed (sweeps)."""
        steps = list(self.current.steps)
        steps[index] = dataclasses.replace(steps[index], speed_mps=speed_mps)
        return dataclasses.replace(self, current=dataclasses.replace(self.current,
                                                                     steps=tuple(steps)))

    @property
    def current_on_s(self) -> float:
        """Time of the first scheduled current step (where the paper's overshoot is measured)."""
        return self.current.steps[0].t_s if self.current.steps else 0.0


def _mismatch(sec: Section) -> dict:
    allowed = set(COEFFICIENTS) | {"mass_kg", "inertia_z_kgm2", "volume_m3"}
    factors = {}
    for key in sec.data:
        if key not in allowed:
            raise sec.fail(key, f"is not a model coefficient ({', '.join(sorted(allowed))})")
        factors[key] = sec.number(key, positive=True)
    return factors


def _faults(cfg: Section) -> tuple[ThrusterFault, ...]:
    out = []
    for sec in cfg.mappings("thruster_faults", "{thruster, at_s, kind, command}"):
        sec.only(("thruster", "at_s", "kind", "command"), "a thruster_faults key")
        out.append(ThrusterFault(sec.integer("thruster", minimum=0),
                                 sec.number("at_s", minimum=0.0),
                                 sec.string("kind", choices=FAULT_KINDS),
                                 sec.number("command", 0.0, minimum=-1.0, maximum=1.0)))
    return tuple(sorted(out, key=lambda f: f.at_s))


# ---------------------------------------------------------------- faults (issue 11)
# ``faults: [{kind, at_s, ...}]``: what the SITL breaks at ``at_s`` (simulated s). ``for_s`` is how
# long it lasts (0: to the end of the run) unless said otherwise.
# ``sensor_link_silent``: the sensor board hangs (no lockstep bundle for ``for_s`` *wall*
# seconds: the autopilot's loop runs on the sensor ticks, so its silence is wall time).
# ``battery_sag``: the pack's voltage drops by ``volts`` from then on (a failed cell).
# ``leak``: the leak detector reads wet, for ``for_s`` simulated s (0: to the end).
# ``over_temperature`` (``celsius``) / ``over_pressure`` (``pascal``): the electronics housing
# reads that from then on (its normal: 30 deg C, 101325 Pa).
# ``sensor_dropout`` / ``sensor_freeze`` of ``sensor`` (SENSOR_NAMES): no samples / the same
# values as at ``at_s`` repeated with new times, for ``for_s``. ``dvl_bottom_lock_loss``: the
# DVL's bottom track stops (its water track goes on), for ``for_s``. ``sensor_bias``: ``sensor``
# reads ``value`` off (compass: deg of heading; depth: m; dvl: m/s on surge; usbl, gps: m
# north), for ``for_s``.
# ``gcs_silent`` / ``pilot_silent``: the launcher's scripted ground station (a pymavlink GCS on
# the autopilot's link) stops its HEARTBEAT / MANUAL_CONTROL at ``at_s``, for ``for_s``.
# ``current_step``: the current jumps to ``speed_mps`` towards ``direction_deg`` for ``for_s``,
# then returns to its schedule. ``disturbance_step``: ``tau`` [X, Y, Z, N] (N, N m) is added to
# the disturbance for ``for_s``.
HOUSING_C, HOUSING_PA = 30.0, 101325.0
SENSOR_NAMES = ("imu", "compass", "depth", "dvl", "usbl", "gps")
SCENARIO_FAULT_KINDS = ("sensor_link_silent", "battery_sag", "leak", "over_temperature",
                        "over_pressure", "sensor_dropout", "sensor_freeze",
                        "dvl_bottom_lock_loss", "sensor_bias", "gcs_silent", "pilot_silent",
                        "current_step", "disturbance_step")
NEEDS_SENSOR = ("sensor_dropout", "sensor_freeze", "sensor_bias")
FAULT_KEYS = ("kind", "at_s", "for_s", "volts", "celsius", "pascal", "sensor", "value",
              "speed_mps", "direction_deg", "tau")


@dataclass(frozen=True)
class Fault:
    """One entry of ``faults:``: its kind, when, and the value its kind reads."""

    kind: str
    at_s: float
    for_s: float = 0.0                 # how long (0: to the end); sensor_link_silent: wall s
    volts: float = 0.0                 # battery_sag
    celsius: float = HOUSING_C         # over_temperature
    pascal: float = HOUSING_PA         # over_pressure
    sensor: str = ""                   # sensor_dropout / sensor_freeze / sensor_bias
    value: float = 0.0                 # sensor_bias
    speed_mps: float = 0.0             # current_step
    direction_deg: float = 0.0         # current_step
    tau: tuple = (0.0, 0.0, 0.0, 0.0)  # disturbance_step

    def active(self, t: float) -> bool:
        """Whether the fault holds at simulated time ``t`` (for the kinds that last)."""
        return t >= self.at_s - 1e-9 and (self.for_s <= 0.0 or t < self.at_s + self.for_s - 1e-9)


def _fault(sec: Section) -> Fault:
    sec.only(FAULT_KEYS, "a fault key")
    kind = sec.string("kind", choices=SCENARIO_FAULT_KINDS)
    sensor = sec.string("sensor", "", choices=SENSOR_NAMES + ("",))
    if kind in NEEDS_SENSOR and not sensor:
        raise sec.fail("sensor", f"is needed by a {kind} fault ({', '.join(SENSOR_NAMES)})")
    tau = sec.vector("tau", 4, (0.0, 0.0, 0.0, 0.0))
    if max(map(abs, tau)) > MAX_DISTURBANCE:
        raise sec.fail("tau", f"must be within +-{MAX_DISTURBANCE:g}")
    return Fault(kind, sec.number("at_s", minimum=0.0), sec.number("for_s", 0.0, minimum=0.0),
                 sec.number("volts", 0.0, minimum=0.0, maximum=100.0),
                 sec.number("celsius", HOUSING_C, minimum=-40.0, maximum=200.0),
                 sec.number("pascal", HOUSING_PA, minimum=0.0, maximum=1.0e6), sensor,
                 sec.number("value", 0.0, minimum=-1.0e3, maximum=1.0e3),
                 sec.number("speed_mps", 0.0, minimum=0.0, maximum=MAX_CURRENT_MPS),
                 sec.number("direction_deg", 0.0, minimum=-360.0, maximum=360.0),
                 tuple(tau))


def _scenario_faults(cfg: Section) -> tuple[Fault, ...]:
    out = [_fault(sec) for sec in cfg.mappings("faults", "{kind, at_s, ...}")]
    return tuple(sorted(out, key=lambda f: f.at_s))
# ---------------------------------------------------------------- end of the faults block


def steps_per_tick(control_rate_hz: float, dt_s: float) -> int:
    """Physics steps in one control (lockstep) tick; ValueError unless the control rate divides
    the physics rate 1/dt_s (the IMU sample must fall on a tick)."""
    if not control_rate_hz >= MIN_CONTROL_RATE_HZ:
        raise ValueError(f"the control rate must be >= {MIN_CONTROL_RATE_HZ:g} Hz, "
                         f"got {control_rate_hz:g}")
    n = round(1.0 / (control_rate_hz * dt_s))
    if n < 1 or abs(n * control_rate_hz * dt_s - 1.0) > 1e-9:
        raise ValueError("control_rate_hz must divide the physics rate 1/dt_s")
    return int(n)


def check_ranges(cfg: Section, scenario: Scenario) -> None:
    """Values the schema's types accept but the world cannot mean."""
    if scenario.eta0[2] < 0.0:
        raise cfg.fail("initial.eta", f"starts {-scenario.eta0[2]:g} m above the surface "
                       "(z is depth, positive down)")
    if max(map(abs, scenario.nu_r0)) > MAX_SPEED_MPS:
        raise cfg.fail("initial.nu_r", f"must be within +-{MAX_SPEED_MPS:g}")
    cur = scenario.current
    speeds = [cur.speed_mps, *(st.speed_mps for st in cur.steps), *scenario.sweep_mps]
    if max(speeds) > MAX_CURRENT_MPS:
        raise cfg.fail("current", f"speed {max(speeds):g} m/s is beyond what the plant "
                       f"integrates (<= {MAX_CURRENT_MPS:g} m/s)")
    if max(scenario.disturbance.amplitude) > MAX_DISTURBANCE:
        raise cfg.fail("disturbance.amplitude", f"must be <= {MAX_DISTURBANCE:g}")


def load_scenario(name: str, overrides: dict | None = None) -> Scenario:
    """``config/scenarios/<name>.yaml``, ``overrides`` (dotted paths, as a campaign varies
    them) applied, validated."""
    cfg = open_scenario(name, overrides)
    initial = cfg.section("initial")
    home = cfg.section("home", {})
    tau_limit = cfg.raw("tau_limit", None)
    sweep = cfg.raw("sweep_mps", [])
    if not isinstance(sweep, list):
        raise cfg.fail("sweep_mps", "must be a list of speeds")
    scenario = Scenario(
        name=cfg.path.stem,
        vehicle=cfg.string("vehicle"),
        gains=cfg.string("gains"),
        dt_s=cfg.number("dt_s", minimum=MIN_DT_S, maximum=0.1),
        duration_s=cfg.number("duration_s", positive=True),
        seed=cfg.integer("seed", minimum=0),
        reference=cfg.string("reference", "none", choices=REFERENCES),
        eta0=initial.vector("eta", 4),  # type: ignore[arg-type]
        nu_r0=initial.vector("nu_r", 4, (0.0, 0.0, 0.0, 0.0)),  # type: ignore[arg-type]
        current=CurrentConfig.from_section(cfg.section("current")),
        disturbance=Disturbance.from_section(cfg.section("disturbance")),
        tau_limit=None if tau_limit is None else cfg.vector("tau_limit", 4, positive=True),
        mismatch=_mismatch(cfg.section("mismatch", {})),
        sweep_mps=tuple(cfg.vector("sweep_mps", len(sweep), minimum=0.0)) if sweep else (),
        frame=cfg.string("frame", "direct4"),
        sensors=cfg.string("sensors", "ideal"),
        control_rate_hz=cfg.number("control_rate_hz", 1000.0, minimum=MIN_CONTROL_RATE_HZ),
        controller=cfg.string("controller", "OSMC"),
        home_lat_deg=home.number("lat_deg", 0.0, minimum=-90.0, maximum=90.0),
        home_lon_deg=home.number("lon_deg", 0.0, minimum=-180.0, maximum=180.0),
        hold_eta=cfg.vector("hold", 4) if cfg.has("hold") else None,  # type: ignore[arg-type]
        sensor_overrides=dict(cfg.section("sensor_overrides", {}).data),
        speedup=str(cfg.raw("speedup", "max")),
        surface=cfg.boolean("surface", False),
        thruster_faults=_faults(cfg),
        battery=BatteryConfig.from_section(cfg.section("battery", {})),
        faults=_scenario_faults(cfg),
    )
    check_ranges(cfg, scenario)
    if scenario.reference == "hold" and scenario.hold_eta is None:
        raise ConfigError(f"{cfg.path}: reference 'hold' needs a 'hold' point [x, y, z, psi]")
    try:
        steps_per_tick(scenario.control_rate_hz, scenario.dt_s)
    except ValueError as exc:
        raise ConfigError(f"{cfg.path}: {exc}") from exc
    if scenario.dt_s > scenario.duration_s:
        raise ConfigError(f"{cfg.path}: dt_s must be shorter than duration_s")
    return scenario
