"""Ocean current and unknown dynamics (DESIGN section 7).

Current in NED: speed U_c(t) along direction alpha_c (from north, towards), where U_c is a mean,
plus scheduled steps, plus a first-order Gauss-Markov part b' + mu b = w (paper Eq. 40) on the
speed, w white noise of intensity ``psd`` (E[w(t) w(s)] = psd delta(t - s); paper: 1e-5),
discretised exactly (Ornstein-Uhlenbeck):

    b_{k+1} = exp(-mu dt) b_k + sqrt(psd / (2 mu) (1 - exp(-2 mu dt))) n_k,   n_k ~ N(0, 1)

The unknown dynamics tau_d = -A sin(omega t) on every axis is paper Eq. 39.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from config.loader import Section


@dataclass(frozen=True)
class CurrentStep:
    t_s: float
    speed_mps: float
    direction_rad: float | None = None   # None: keep the direction


@dataclass(frozen=True)
class CurrentConfig:
    speed_mps: float = 0.0
    direction_rad: float = 0.0
    steps: tuple[CurrentStep, ...] = ()
    gm_mu: float = 1.0
    gm_psd: float = 0.0

    @classmethod
    def from_section(cls, sec: Section) -> "CurrentConfig":
        parsed = []
        for st in sec.mappings("steps", "{t_s, speed_mps[, direction_deg]}"):
            direction = st.number("direction_deg", None) if st.has("direction_deg") else None
            parsed.append(CurrentStep(st.number("t_s", minimum=0.0),
                                      st.number("speed_mps", minimum=0.0),
                                      None if direction is None else math.radians(direction)))
        gm = sec.section("gauss_markov", {})
        return cls(speed_mps=sec.number("speed_mps", 0.0, minimum=0.0),
                   direction_rad=math.radians(sec.number("direction_deg", 0.0)),
                   steps=tuple(sorted(parsed, key=lambda s: s.t_s)),
                   gm_mu=gm.number("mu", 1.0, positive=True),
                   gm_psd=gm.number("psd", 0.0, minimum=0.0))


class OceanCurrent:
    """Stateful current: ``advance(t)`` moves the Gauss-Markov part to time t and returns
    (v_N, v_E, v_D) in m/s. Deterministic for a seed and a sequence of times."""

    _BLOCK = 4096

    def __init__(self, cfg: CurrentConfig, seed: int = 0):
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.t = 0.0
        self.b = 0.0
        self._noise = self.rng.standard_normal(self._BLOCK).tolist()
        self._k = 0
        self._dt_cached = -1.0
        self._decay = self._sd = 0.0
        self._gauss_markov = cfg.gm_psd > 0.0
        # Scheduled part as (start time, speed, direction) segments, the first from t = 0.
        segments = [(0.0, cfg.speed_mps, cfg.direction_rad)]
        for step in cfg.steps:
            direction = segments[-1][2] if step.direction_rad is None else step.direction_rad
            segments.append((step.t_s, step.speed_mps, direction))
        self._segments = segments
        self._enter(0)
        self.velocity_ned = self._compose(0.0)

    def _normal(self) -> float:
        if self._k == self._BLOCK:
            self._noise = self.rng.standard_normal(self._BLOCK).tolist()
            self._k = 0
        self._k += 1
        return self._noise[self._k - 1]

    def mean_at(self, t: float) -> tuple[float, float]:
        """(speed, direction) of the scheduled part at time t."""
        speed, direction = self.cfg.speed_mps, self.cfg.direction_rad
        for start, seg_speed, seg_direction in self._segments:
            if t < start:
                break
            speed, direction = seg_speed, seg_direction
        return speed, direction

    def _enter(self, index: int) -> None:
        """Segment ``index`` is the scheduled part from now on (its direction's cos and sin
        taken once: only the speed varies step by step)."""
        segs = self._segments
        self._index = index
        _, self._speed, direction = segs[index]
        self._cos, self._sin = math.cos(direction), math.sin(direction)
        self._next_start = segs[index + 1][0] if index + 1 < len(segs) else math.inf

    def _compose(self, t: float) -> tuple[float, float, float]:
        while t >= self._next_start:               # times only move forward
            self._enter(self._index + 1)
        speed = self._speed + self.b
        return speed * self._cos, speed * self._sin, 0.0

    def advance(self, t: float) -> tuple[float, float, float]:
        dt = t - self.t
        if dt > 0.0:
            if self._gauss_markov:
                if dt != self._dt_cached:
                    mu = self.cfg.gm_mu
                    self._decay = math.exp(-mu * dt)
                    self._sd = math.sqrt(self.cfg.gm_psd / (2.0 * mu) * (1.0 - self._decay ** 2))
                    self._dt_cached = dt
                self.b = self._decay * self.b + self._sd * self._normal()
            self.t = t
        self.velocity_ned = self._compose(t)
        return self.velocity_ned


@dataclass(frozen=True)
class Disturbance:
    """tau_d = -amplitude * sin(omega t) per axis (Eq. 39); zero amplitude turns it off."""

    amplitude: tuple[float, float, float, float] = (10.0, 10.0, 10.0, 10.0)
    omega_radps: float = 0.2

    @classmethod
    def from_section(cls, sec: Section) -> "Disturbance":
        return cls(amplitude=sec.vector("amplitude", 4, minimum=0.0),  # type: ignore[arg-type]
                   omega_radps=sec.number("omega_radps", minimum=0.0))

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        s = -math.sin(self.omega_radps * t)
        a = self.amplitude
        return (a[0] * s, a[1] * s, a[2] * s, a[3] * s)
