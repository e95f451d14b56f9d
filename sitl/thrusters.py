"""Simulated thrusters (DESIGN 5): normalised commands -> per-thruster thrust -> tau = B f.

Each thruster turns its command in [-1, 1] into a steady thrust through its ``ThrusterCurve``
(deadband, power law, forward/reverse limits), and the delivered thrust follows that steady
value through a first-order lag T f' = f_ss - f, discretised exactly for a command held over
the step (zero-order hold):

    f_{k+1} = f_ss + exp(-dt / T) (f_k - f_ss)            (T = 0: f_{k+1} = f_ss, no lag)

The body force/moment is tau = B f with the frame's allocation columns. This runs once per
1 kHz physics step: the module is compiled with mypyc (setup.py), so its loops are typed. No
watchdog here (a later issue). A stuck thruster (a scenario fault, ``stick``) drives its own
command whatever it is sent.
"""
from __future__ import annotations

import math
from typing import Final, Sequence

from autopilot.model import Frame, Vec4

# RPM estimate: T200-class thrust grows ~ rpm^2, about 3800 rpm at full thrust.
RPM_AT_FULL_THRUST: Final = 3800.0


class _Column:
    """One thruster's column of B as native floats (X, Y, Z, N per newton)."""

    def __init__(self, column: Vec4):
        self.x, self.y, self.z, self.n = (float(column[0]), float(column[1]), float(column[2]),
                                          float(column[3]))


class Lag:
    """``step(f_ss, f, decay) -> (f_next, tau)`` for these B columns. Each axis is summed from
    0.0 in thruster order, as ``tau += b_i f_i`` would, over the nonzero entries of B only:
    leaving a zero out changes no bit (a sum that starts at +0.0 is never -0.0, and x + 0.0 is
    x for every other x) and saves most of the products (a vectored frame's Z row is zero for
    its horizontal thrusters). A class of native floats, not a closure over lists: compiled,
    its call and its reads of B are native."""

    def __init__(self, columns: tuple[Vec4, ...]):
        self.columns = [_Column(c) for c in columns]

    def step(self, s: tuple[float, ...], f: tuple[float, ...], d: tuple[float, ...]
             ) -> tuple[tuple[float, ...], Vec4]:
        t: list[float] = []
        tx = ty = tz = tn = 0.0
        columns = self.columns
        for i in range(len(s)):
            si = s[i]
            ti = si + d[i] * (f[i] - si)
            t.append(ti)
            b = columns[i]
            if b.x != 0.0:
                tx += b.x * ti
            if b.y != 0.0:
                ty += b.y * ti
            if b.z != 0.0:
                tz += b.z * ti
            if b.n != 0.0:
                tn += b.n * ti
        return tuple(t), (tx, ty, tz, tn)


class ThrusterArray:
    """The frame's thrusters, stepped with the physics: ``step(commands, dt_s) -> tau``."""

    def __init__(self, frame: Frame):
        self.frame = frame
        self.count = len(frame.thrusters)
        self._curves = [t.curve for t in frame.thrusters]
        self._time_constants_s = tuple(t.curve.time_constant_s for t in frame.thrusters)
        self._forward_n = tuple(t.curve.max_forward_n for t in frame.thrusters)
        self._reverse_n = tuple(t.curve.max_reverse_n for t in frame.thrusters)
        # Columns of B, (X, Y, Z, N) per newton of each thruster: tau = sum_i f_i column_i.
        self._lag = Lag(tuple(t.column for t in frame.thrusters))
        self._dt_cached_s = -1.0
        self._decay: tuple[float, ...] = ()
        self.stuck: dict[int, float] = {}      # thruster -> the command it drives (a fault)
        self.reset()

    def stick(self, thruster: int, command: float) -> None:
        """A stuck thruster (scenario fault): it drives ``command`` from now on, whatever it is
        sent (a jammed ESC, a fouled propeller held by the plant)."""
        if not 0 <= thruster < self.count:
            raise ValueError(f"thruster index must be 0..{self.count - 1}, got {thruster}")
        self.stuck[thruster] = command

    def reset(self) -> None:
        """All thrust back to zero, commands to neutral."""
        zeros = (0.0,) * self.count
        self.thrust_n: tuple[float, ...] = zeros       # delivered thrust per thruster (N)
        self.commands: tuple[float, ...] = zeros       # last commands after clipping, [-1, 1]
        self.tau: Vec4 = (0.0, 0.0, 0.0, 0.0)          # last B f: X, Y, Z (N), N (N m)
        self._steady_n: tuple[float, ...] = zeros      # curve(commands): where the lag heads
        self._raw: tuple | None = None                 # commands as given, to skip re-evaluation

    def _decays(self, dt_s: float) -> tuple[float, ...]:
        # exp(-dt/T) per thruster, cached: dt is nearly always the same physics step.
        if dt_s != self._dt_cached_s:
            if not dt_s >= 0.0:
                raise ValueError(f"thruster dt must be >= 0 s, got {dt_s}")
            self._decay = tuple(math.exp(-dt_s / T) if T > 0.0 else 0.0
                                for T in self._time_constants_s)
            self._dt_cached_s = dt_s
        return self._decay

    def _set_commands(self, raw: tuple) -> None:
        if len(raw) != self.count:
            raise ValueError(f"{self.frame.name}: expected {self.count} thruster commands, "
                             f"got {len(raw)}")
        clipped = tuple([0.0 if c != c else (1.0 if c > 1.0 else (-1.0 if c < -1.0 else float(c)))
                         for c in raw])                     # c != c: NaN means neutral
        self.commands = clipped
        self._steady_n = tuple([curve.thrust_n(c) for curve, c in zip(self._curves, clipped)])
        self._raw = raw

    def step(self, commands: Sequence[float], dt_s: float) -> Vec4:
        """Apply ``commands`` (one per thruster, normalised; outside [-1, 1] clipped, NaN -> 0)
        for ``dt_s`` seconds; returns tau = B f (N, N m) from the thrust at the end of the step."""
        raw = commands if type(commands) is tuple else tuple(commands)
        if self.stuck:
            raw = tuple([self.stuck.get(i, c) for i, c in enumerate(raw)])
        if raw != self._raw:        # commands are held between control updates: skip the curves
            self._set_commands(raw)
        decay = self._decay if dt_s == self._dt_cached_s else self._decays(dt_s)
        self.thrust_n, self.tau = self._lag.step(self._steady_n, self.thrust_n, decay)
        return self.tau

    @property
    def rpm(self) -> tuple[float, ...]:
        """Estimated shaft speed per thruster (rpm, signed like the thrust): thrust ~ rpm^2, so
        rpm = sign(f) 3800 sqrt(|f| / limit), the limit being the forward or reverse maximum."""
        out = []
        for f, fwd, rev in zip(self.thrust_n, self._forward_n, self._reverse_n):
            if f >= 0.0:
                out.append(RPM_AT_FULL_THRUST * math.sqrt(f / fwd))
            else:
                out.append(-RPM_AT_FULL_THRUST * math.sqrt(-f / rev))
        return tuple(out)
