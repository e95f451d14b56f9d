"""4-DOF ROV model (surge, sway, heave, yaw): paper Eq. 4-9, shared by the controllers and the SITL.

Notation as in Fossen's ``gnc.py``: eta = [x, y, z, psi] in NED, nu = [u, v, w, r] in the body
frame (FRD),

    eta' = J(psi) nu                                  (Eq. 4)
    M nu' + C(nu) nu + D(nu) nu + g = tau             (Eq. 5)

``M`` and ``D`` are diagonal and only ``J`` and ``C`` couple the axes, so the hot paths use the
scalar forms (``n_function``, ``J_apply``, ``J_T_apply``); the 4x4 matrices are there for clarity,
tests and plots.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from autopilot.scalars import NTerms, finite, ssa  # noqa: F401 (part of the model)
from autopilot.thruster_curve import ThrusterCurve  # noqa: F401 (part of the model)
from config.loader import ConfigError, open_config

Vec4 = tuple[float, float, float, float]

COEFFICIENTS = ("X_udot", "Y_vdot", "Z_wdot", "N_rdot", "X_u", "Y_v", "Z_w", "N_r",
                "X_uu", "Y_vv", "Z_ww", "N_rr")


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Rigid-body and hydrodynamic parameters (SI units, SNAME signs: added mass and damping < 0)."""

    name: str
    mass_kg: float
    inertia_z_kgm2: float
    volume_m3: float
    dimensions_m: tuple[float, float, float]
    max_depth_m: float
    water_density_kgm3: float
    gravity_mps2: float
    X_udot: float
    Y_vdot: float
    Z_wdot: float
    N_rdot: float
    X_u: float
    Y_v: float
    Z_w: float
    N_r: float
    X_uu: float
    Y_vv: float
    Z_ww: float
    N_rr: float

    # Derived plain floats for the hot paths (set in __post_init__).
    m11: float = dataclasses.field(init=False)
    m22: float = dataclasses.field(init=False)
    m33: float = dataclasses.field(init=False)
    m44: float = dataclasses.field(init=False)
    g_z: float = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "m11", self.mass_kg - self.X_udot)          # Eq. 6
        put(self, "m22", self.mass_kg - self.Y_vdot)
        put(self, "m33", self.mass_kg - self.Z_wdot)
        put(self, "m44", self.inertia_z_kgm2 - self.N_rdot)
        # Eq. 9 with erratum 8.2: g_z = -(W - B), on the left of Eq. 5 (+12.95 N: it floats up).
        put(self, "g_z", -(self.weight_n - self.buoyancy_n))

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_mps2

    @property
    def buoyancy_n(self) -> float:
        return self.water_density_kgm3 * self.gravity_mps2 * self.volume_m3

    @property
    def M_diag(self) -> Vec4:
        return (self.m11, self.m22, self.m33, self.m44)

    def scaled(self, factors: dict[str, float]) -> "VehicleParams":
        """A copy with coefficients multiplied by ``factors`` (model mismatch, e.g. {'X_u': 1.2})."""
        unknown = set(factors) - set(COEFFICIENTS) - {"mass_kg", "inertia_z_kgm2", "volume_m3"}
        if unknown:
            raise ValueError(f"unknown model coefficient(s) to scale: {', '.join(sorted(unknown))}")
        changes = {k: getattr(self, k) * float(f) for k, f in factors.items()}
        return dataclasses.replace(self, **changes)


def load_vehicle(name: str = "lingrui") -> VehicleParams:
    """Load ``config/vehicles/<name>.yaml`` (or a path) into a validated VehicleParams."""
    cfg = open_config("vehicles", name)
    added = cfg.section("added_mass")
    linear = cfg.section("linear_damping")
    quad = cfg.section("quadratic_damping")
    values: dict = {}
    for sec, keys in ((added, COEFFICIENTS[0:4]), (linear, COEFFICIENTS[4:8]),
                      (quad, COEFFICIENTS[8:12])):
        for key in keys:
            values[key] = sec.number(key, maximum=0.0)
    params = VehicleParams(
        name=cfg.string("name"),
        mass_kg=cfg.number("mass_kg", positive=True),
        inertia_z_kgm2=cfg.number("inertia_z_kgm2", positive=True),
        volume_m3=cfg.number("volume_m3", positive=True),
        dimensions_m=cfg.vector("dimensions_m", 3, positive=True),
        max_depth_m=cfg.number("max_depth_m", positive=True),
        water_density_kgm3=cfg.number("water_density_kgm3", positive=True),
        gravity_mps2=cfg.number("gravity_mps2", positive=True),
        **values,
    )
    if min(params.M_diag) <= 0.0:
        raise ConfigError(f"{cfg.path}: rigid-body plus added mass must be positive on every axis")
    return params


# ---------------------------------------------------------------- kinematics (Eq. 4)

def J(psi: float) -> np.ndarray:
    """J(psi): body -> NED for the 4-DOF model (Eq. 4)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)


def J_dot(psi: float, r: float) -> np.ndarray:
    """dJ/dt = r dJ/dpsi."""
    c, s = math.cos(psi), math.sin(psi)
    return r * np.array([[-s, -c, 0, 0], [c, -s, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=float)


def J_apply(c: float, s: float, a: Vec4) -> Vec4:
    """J(psi) a with c = cos(psi), s = sin(psi): body -> NED."""
    return (c * a[0] - s * a[1], s * a[0] + c * a[1], a[2], a[3])


def J_T_apply(c: float, s: float, a: Vec4) -> Vec4:
    """J(psi)^T a = J(psi)^-1 a: NED -> body."""
    return (c * a[0] + s * a[1], -s * a[0] + c * a[1], a[2], a[3])


# ---------------------------------------------------------------- kinetics (Eq. 5-9)

def M(p: VehicleParams) -> np.ndarray:
    """Rigid-body plus added mass (Eq. 6)."""
    return np.diag(p.M_diag)


def C(p: VehicleParams, nu: Vec4) -> np.ndarray:
    """Coriolis and centripetal matrix (Eq. 7, erratum 8.3: skew-symmetric as printed)."""
    u, v = nu[0], nu[1]
    return np.array([[0, 0, 0, -p.m22 * v],
                     [0, 0, 0, p.m11 * u],
                     [0, 0, 0, 0],
                     [p.m22 * v, -p.m11 * u, 0, 0]], dtype=float)


def D(p: VehicleParams, nu: Vec4) -> np.ndarray:
    """Linear plus quadratic damping (Eq. 8), positive definite."""
    u, v, w, r = nu
    return -np.diag([p.X_u + p.X_uu * abs(u), p.Y_v + p.Y_vv * abs(v),
                     p.Z_w + p.Z_ww * abs(w), p.N_r + p.N_rr * abs(r)])


def g(p: VehicleParams) -> np.ndarray:
    """Restoring force (Eq. 9 with erratum 8.2): +12.95 N in z for Lingrui, it floats up."""
    return np.array([0.0, 0.0, p.g_z, 0.0])


def n_function(p: VehicleParams) -> Callable[[float, float, float, float], Vec4]:
    """n(u, v, w, r) = C(nu) nu + D(nu) nu + g in scalar form, what the matrices above multiply
    out to (``autopilot.scalars.NTerms``: compiled, its ``n`` a native call for the
    controllers)."""
    return NTerms(p)


# ---------------------------------------------------------------- thrusters and frame

@dataclass(frozen=True)
class Thruster:
    name: str
    position_m: tuple[float, float, float]      # body FRD, from the origin of the body frame
    direction: tuple[float, float, float]       # unit thrust direction for a positive command
    curve: ThrusterCurve

    @property
    def column(self) -> Vec4:
        """Its column of the allocation matrix: [X, Y, Z, N] per newton of thrust."""
        (rx, ry, _), (dx, dy, dz) = self.position_m, self.direction
        return (dx, dy, dz, rx * dy - ry * dx)


@dataclass(frozen=True)
class Frame:
    name: str
    thrusters: tuple[Thruster, ...]

    @property
    def B(self) -> np.ndarray:
        """Allocation (configuration) matrix, tau = B f: 4 x n."""
        return np.array([t.column for t in self.thrusters]).T

    @property
    def lower_n(self) -> np.ndarray:
        return np.array([-t.curve.max_reverse_n for t in self.thrusters])

    @property
    def upper_n(self) -> np.ndarray:
        return np.array([t.curve.max_forward_n for t in self.thrusters])


def _curve(sec, base: ThrusterCurve | None = None) -> ThrusterCurve:
    get = (lambda key: sec.number(key, getattr(base, key))) if base else sec.number
    curve = ThrusterCurve(max_forward_n=get("max_forward_n"), max_reverse_n=get("max_reverse_n"),
                          deadband=get("deadband"), exponent=get("exponent"),
                          time_constant_s=get("time_constant_s"))
    if curve.max_forward_n <= 0 or curve.max_reverse_n <= 0 or curve.exponent <= 0:
        raise sec.fail("max_forward_n", "limits and exponent must be > 0")
    if not 0.0 <= curve.deadband < 1.0 or curve.time_constant_s < 0.0:
        raise sec.fail("deadband", "deadband must be in [0, 1) and time_constant_s >= 0")
    return curve


def load_frame(name: str = "vectored6") -> Frame:
    """Load ``config/frames/<name>.yaml``: a default thruster curve and the thrusters' geometry;
    the allocation matrix must reach all four degrees of freedom."""
    cfg = open_config("frames", name)
    base = _curve(cfg.section("thruster_model"))
    items = cfg.raw("thrusters")
    if not isinstance(items, list) or not items:
        raise cfg.fail("thrusters", "must be a non-empty list")
    thrusters = []
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise cfg.fail(f"thrusters[{i}]", "must be a mapping")
        sec = type(cfg)(item, cfg.path, f"thrusters[{i}].")
        direction = np.array(sec.vector("direction", 3))
        norm = float(np.linalg.norm(direction))
        if norm < 1e-9:
            raise sec.fail("direction", "must not be zero")
        thrusters.append(Thruster(name=sec.string("name"), position_m=sec.vector("position_m", 3),
                                  direction=tuple(float(v) for v in direction / norm),
                                  curve=_curve(sec.section("curve", {}), base)))
    frame = Frame(cfg.string("name"), tuple(thrusters))
    if np.linalg.matrix_rank(frame.B) < 4:
        raise ConfigError(f"{cfg.path}: thrusters do not reach all of surge, sway, heave, yaw")
    return frame
