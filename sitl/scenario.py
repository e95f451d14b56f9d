"""Scenarios (``config/scenarios/<name>.yaml``): the simulated world of one run, validated at load."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from autopilot.model import COEFFICIENTS, Vec4
from config.loader import ConfigError, Section, open_config
from sitl.environment import CurrentConfig, Disturbance

REFERENCES = ("helix", "comb")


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


def load_scenario(name: str) -> Scenario:
    cfg = open_config("scenarios", name)
    initial = cfg.section("initial")
    tau_limit = cfg.raw("tau_limit", None)
    sweep = cfg.raw("sweep_mps", [])
    if not isinstance(sweep, list):
        raise cfg.fail("sweep_mps", "must be a list of speeds")
    scenario = Scenario(
        name=cfg.path.stem,
        vehicle=cfg.string("vehicle"),
        gains=cfg.string("gains"),
        dt_s=cfg.number("dt_s", positive=True, maximum=0.1),
        duration_s=cfg.number("duration_s", positive=True),
        seed=cfg.integer("seed", minimum=0),
        reference=cfg.string("reference", choices=REFERENCES),
        eta0=initial.vector("eta", 4),  # type: ignore[arg-type]
        nu_r0=initial.vector("nu_r", 4, (0.0, 0.0, 0.0, 0.0)),  # type: ignore[arg-type]
        current=CurrentConfig.from_section(cfg.section("current")),
        disturbance=Disturbance.from_section(cfg.section("disturbance")),
        tau_limit=None if tau_limit is None else cfg.vector("tau_limit", 4, positive=True),
        mismatch=_mismatch(cfg.section("mismatch", {})),
        sweep_mps=tuple(cfg.vector("sweep_mps", len(sweep), minimum=0.0)) if sweep else (),
    )
    if scenario.dt_s > scenario.duration_s:
        raise ConfigError(f"{cfg.path}: dt_s must be shorter than duration_s")
    return scenario
