"""Campaign files (``config/campaigns/<name>.yaml``): a base scenario and what varies, validated
at load, expanded into runs, each a pure function of (scenario, overrides, seed) named by a
hash of them.

    name: envelope                     # default: the file's name
    scenario: helix                    # config/scenarios/NAME (faults/NAME for a fault)
    runner: inprocess                  # inprocess | sitl (rov-sitl, two processes) | closed_loop
    thrusters: hil                     # the sitl runner's --thrusters: hil | can | serial
    duration_s: 60                     # default: the scenario's
    seeds: 5                           # runs per point: seed = the scenario's seed + 0..N-1
    tolerance: {metric: rmse_after_5s_m, max: 0.05}   # a run succeeds at or under it
    grid:                              # every combination; keys are dotted scenario keys
      current.speed_mps: {from: 0.0, to: 2.0, step: 0.1}
      controller: [OSMC, DSMC, PID]
    random:                            # seeded draws, each crossed with the grid
      draws: 20
      seed: 1
      keys:
        disturbance.omega_radps: {uniform: [0.1, 0.5]}
        current.direction_deg: {choice: [0, 90, 180, 270]}

A key may also be ``sensor_noise_scale`` (every noise figure of the scenario's sensor suite,
``config/sensors/<sensors>.yaml`` with its ``sensor_overrides``, times the value) or
``thruster_faults`` / ``faults`` (a list, replacing the scenario's).
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from config.loader import ConfigError, Section, config_path, load_yaml, merged
from config.scenario_keys import open_scenario

RUNNERS = ("inprocess", "sitl", "closed_loop")
THRUSTERS = ("hil", "can", "serial")
CAMPAIGN_KEYS = ("name", "scenario", "runner", "thrusters", "duration_s", "seeds", "tolerance",
                 "grid", "random")
NOISE_SCALE = "sensor_noise_scale"
NOISE_WORDS = ("noise", "sigma", "walk")       # the sensor keys that are noise figures
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class RunSpec:
    """One run, everything a worker needs: a pure function of these fields."""

    key: str
    scenario: str
    runner: str
    thrusters: str
    duration_s: float | None
    point: dict            # varied key -> value as the campaign file gives it, seed included
    overrides: dict        # dotted scenario key -> value, as applied to the scenario


@dataclass(frozen=True)
class Campaign:
    name: str
    path: Path
    data: dict                       # the file as loaded
    scenario: str
    runner: str
    thrusters: str
    duration_s: float | None
    seeds: int
    tolerance_metric: str
    tolerance_max: float
    grid: dict[str, list]
    draws: list[dict]                # the random points, drawn at load (seeded)

    @property
    def varied(self) -> list[str]:
        keys = list(self.grid) + [k for d in self.draws[:1] for k in d if k not in self.grid]
        return keys + ["seed"]

    @property
    def fingerprint(self) -> str:
        return _digest({k: v for k, v in self.data.items() if k != "tolerance"})

    def points(self) -> list[dict]:
        """The grid's product crossed with the random draws (each a dict of varied values)."""
        combos = [dict(zip(self.grid, values))
                  for values in itertools.product(*self.grid.values())]
        return [{**c, **d} for c in combos for d in (self.draws or [{}])]

    def runs(self) -> list[RunSpec]:
        base = open_scenario(self.scenario)
        seed0 = base.integer("seed", minimum=0)
        out = []
        for point in self.points():
            overrides = scenario_overrides(base, point)
            for i in range(self.seeds):
                seeded = {**overrides, "seed": seed0 + i}
                key = _digest({"scenario": self.scenario, "runner": self.runner,
                               "thrusters": self.thrusters, "duration_s": self.duration_s,
                               "overrides": seeded})
                out.append(RunSpec(key, self.scenario, self.runner, self.thrusters,
                                   self.duration_s, {**point, "seed": seed0 + i}, seeded))
        return out


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def scenario_overrides(base: Section, point: dict) -> dict:
    """A point's values as dotted scenario overrides, ``sensor_noise_scale`` spelled out."""
    out = {k: v for k, v in point.items() if k != NOISE_SCALE}
    if NOISE_SCALE in point:
        suite = load_yaml(config_path("sensors", base.string("sensors", "ideal")))
        actual = merged(suite, dict(base.raw("sensor_overrides", {}) or {}))
        actual = merged(actual, out.get("sensor_overrides", {}))
        out["sensor_overrides"] = _scaled_noise(actual, float(point[NOISE_SCALE]))
    return out


def _scaled_noise(tree: Any, k: float, name: str = "") -> Any:
    if isinstance(tree, dict):
        return {key: _scaled_noise(v, k, key) for key, v in tree.items()}
    if isinstance(tree, (int, float)) and not isinstance(tree, bool) and \
            any(w in name for w in NOISE_WORDS):
        return tree * k
    return tree


# ---------------------------------------------------------------------- loading
def load_campaign(name: str) -> Campaign:
    """``config/campaigns/<name>.yaml`` (or a path), checked; its random points drawn."""
    path = config_path("campaigns", name)
    cfg = Section(load_yaml(path), path)
    cfg.only(CAMPAIGN_KEYS, "a campaign key")
    scenario = cfg.string("scenario")
    try:
        open_scenario(scenario)
    except ConfigError as exc:
        raise cfg.fail("scenario", str(exc)) from exc
    tol = cfg.section("tolerance", {"metric": "rmse_after_5s_m", "max": 0.05})
    tol.only(("metric", "max"), "a 'tolerance' key")
    campaign = Campaign(
        name=cfg.string("name", path.stem), path=path, data=dict(cfg.data), scenario=scenario,
        runner=cfg.string("runner", "inprocess", choices=RUNNERS),
        thrusters=cfg.string("thrusters", "hil", choices=THRUSTERS),
        duration_s=cfg.number("duration_s", positive=True) if cfg.has("duration_s") else None,
        seeds=cfg.integer("seeds", 1, minimum=1),
        tolerance_metric=tol.string("metric", "rmse_after_5s_m"),
        tolerance_max=tol.number("max", 0.05, positive=True),
        grid=_grid(cfg.section("grid", {})), draws=_draws(cfg.section("random", {})))
    if campaign.runner != "sitl" and campaign.thrusters != "hil":
        raise cfg.fail("thrusters", f"'{campaign.thrusters}' needs runner: sitl "
                       "(the in-process runner and the closed loop fly HIL thrusters)")
    total = len(campaign.points()) * campaign.seeds
    if total > MAX_RUNS:
        raise cfg.fail("grid", f"{total} runs: more than {MAX_RUNS}")
    _check_first_point(cfg, campaign)
    return campaign


def _check_first_point(cfg: Section, campaign: Campaign) -> None:
    """Load the scenario with the first point's values: a misspelt key fails here, at load,
    not in every run."""
    point = campaign.points()[0]
    try:
        open_scenario(campaign.scenario, scenario_overrides(open_scenario(campaign.scenario),
                                                            point))
    except ConfigError as exc:
        raise ConfigError(f"{cfg.path}: the first point {point}: {exc}") from exc


def _grid(sec: Section) -> dict[str, list]:
    return {key: _values(sec, key) for key in sec.data}


def _values(sec: Section, key: str) -> list:
    raw = sec.raw(key)
    if isinstance(raw, list):
        if not raw:
            raise sec.fail(key, "an empty list of values")
        return raw
    if isinstance(raw, dict) and set(raw) == {"from", "to", "step"}:
        rng = sec.section(key)
        lo, hi = rng.number("from"), rng.number("to")
        step = rng.number("step", positive=True)
        n = math.floor((hi - lo) / step + 1e-9) + 1
        if n < 1:
            raise sec.fail(key, "'to' is below 'from'")
        return [round(lo + i * step, 10) for i in range(n)]
    raise sec.fail(key, "must be a list of values or {from, to, step}")


def _draws(sec: Section) -> list[dict]:
    if not sec.data:
        return []
    sec.only(("draws", "seed", "keys"), "a 'random' key")
    n = sec.integer("draws", minimum=1)
    rng = random.Random(sec.integer("seed", 0, minimum=0))
    keys = sec.section("keys")
    laws = {key: _law(keys, key) for key in keys.data}
    return [{key: law(rng) for key, law in laws.items()} for _ in range(n)]


def _law(sec: Section, key: str):
    law = sec.section(key)
    law.only(("uniform", "normal", "choice"), "a draw (uniform, normal or choice)")
    if len(law.data) != 1:
        raise sec.fail(key, "one of uniform: [lo, hi], normal: [mean, sigma], choice: [...]")
    if law.has("choice"):
        options = law.raw("choice")
        if not isinstance(options, list) or not options:
            raise law.fail("choice", "must be a non-empty list")
        return lambda rng: rng.choice(options)
    kind = "uniform" if law.has("uniform") else "normal"
    a, b = law.vector(kind, 2)
    if kind == "uniform":
        return lambda rng: rng.uniform(a, b)
    return lambda rng: rng.gauss(a, b)
