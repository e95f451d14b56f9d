"""Gain sets (``config/gains/<name>.yaml``) loaded into typed, validated objects."""
from __future__ import annotations

from dataclasses import dataclass

from config.loader import Section, open_config
from autopilot.messages import Vec4


@dataclass(frozen=True)
class SMCGains:
    K: Vec4
    rho: Vec4
    sigma: float
    eta_dot: str  # "ground" or "water" (erratum 8.5)


@dataclass(frozen=True)
class DSMCGains:
    K_eta: Vec4
    rho: Vec4
    sigma: float
    K_v: Vec4
    Psi: Vec4
    Gamma: Vec4
    theta: float


@dataclass(frozen=True)
class ObserverGains:
    alpha: float
    zero_omega_start: bool


@dataclass(frozen=True)
class PIDGains:
    pos_P: Vec4
    vel_P: Vec4
    vel_I: Vec4
    vel_D: Vec4
    vel_IMAX: Vec4


@dataclass(frozen=True)
class GainSet:
    name: str
    smc: SMCGains
    dsmc: DSMCGains
    observer: ObserverGains
    pid: PIDGains


def _pos4(sec: Section, key: str) -> Vec4:
    return sec.vector(key, 4, positive=True)  # type: ignore[return-value]


def _smc(sec: Section) -> SMCGains:
    return SMCGains(K=_pos4(sec, "K"), rho=_pos4(sec, "rho"),
                    sigma=sec.number("sigma", positive=True),
                    eta_dot=sec.string("eta_dot", "ground", choices=("ground", "water")))


def _dsmc(sec: Section) -> DSMCGains:
    return DSMCGains(K_eta=_pos4(sec, "K_eta"), rho=_pos4(sec, "rho"),
                     sigma=sec.number("sigma", positive=True), K_v=_pos4(sec, "K_v"),
                     Psi=_pos4(sec, "Psi"), Gamma=_pos4(sec, "Gamma"),
                     theta=sec.number("theta", positive=True))


def _observer(sec: Section) -> ObserverGains:
    return ObserverGains(alpha=sec.number("alpha", positive=True),
                         zero_omega_start=sec.boolean("zero_omega_start", False))


def _pid(sec: Section) -> PIDGains:
    return PIDGains(pos_P=_pos4(sec, "pos_P"), vel_P=_pos4(sec, "vel_P"),
                    vel_I=sec.vector("vel_I", 4, minimum=0.0),  # type: ignore[arg-type]
                    vel_D=sec.vector("vel_D", 4, minimum=0.0),  # type: ignore[arg-type]
                    vel_IMAX=sec.vector("vel_IMAX", 4, minimum=0.0))  # type: ignore[arg-type]


def load_gains(name: str = "paper") -> GainSet:
    """Load ``config/gains/<name>.yaml`` (or a path); every key is checked, with its file named."""
    cfg = open_config("gains", name)
    return GainSet(name=str(name), smc=_smc(cfg.section("smc")),
                   dsmc=_dsmc(cfg.section("dsmc")),
                   observer=_observer(cfg.section("observer")),
                   pid=_pid(cfg.section("pid")))
