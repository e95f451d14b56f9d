"""Simulated battery and thruster current draw: what the ESCs and the thruster board report.

The pack is a coulomb counter with an open-circuit voltage linear in the state of charge and a
series resistance: good enough for the voltage sag and the slow discharge the autopilot's
telemetry shows, not a cell model (no polarisation, no temperature). No clock of its own: the
caller passes each step's current and duration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from config.loader import Section

# T200-class thruster at 16 V: about 24 A at full forward thrust, 0.1 A idle (the ESC's own draw).
T200_FULL_CURRENT_A: Final = 24.0
T200_IDLE_CURRENT_A: Final = 0.1
T200_NOMINAL_V: Final = 16.0
_MIN_VOLTAGE_V: Final = 1.0          # keeps the constant-power scaling finite on a flat pack


@dataclass(frozen=True)
class BatteryConfig:
    cells: int = 4                    # in series
    capacity_ah: float = 18.0
    internal_ohm: float = 0.03        # the whole pack's series resistance
    v_full_per_cell: float = 4.2      # open circuit at soc 1
    v_empty_per_cell: float = 3.3     # open circuit at soc 0
    soc0: float = 1.0                 # state of charge at the start, 0..1

    @classmethod
    def from_section(cls, section: Section) -> "BatteryConfig":
        """Keys (all optional, the defaults above): cells, capacity_ah, internal_ohm,
        v_full_per_cell, v_empty_per_cell (below v_full_per_cell), soc0 (0..1)."""
        d = cls()
        cells = section.integer("cells", d.cells, minimum=1)
        capacity = section.number("capacity_ah", d.capacity_ah, positive=True)
        resistance = section.number("internal_ohm", d.internal_ohm, minimum=0.0)
        v_full = section.number("v_full_per_cell", d.v_full_per_cell, positive=True)
        v_empty = section.number("v_empty_per_cell", d.v_empty_per_cell, positive=True)
        if v_empty >= v_full:
            raise section.fail("v_empty_per_cell",
                               f"must be below v_full_per_cell ({v_full}), got {v_empty}")
        soc0 = section.number("soc0", d.soc0, minimum=0.0, maximum=1.0)
        return cls(cells, capacity, resistance, v_full, v_empty, soc0)


class Battery:
    """The pack: ``step(current_a, dt_s)`` draws charge; ``voltage_v`` is the terminal voltage."""

    def __init__(self, config: BatteryConfig = BatteryConfig()):
        self.config = config
        self.soc = min(1.0, max(0.0, config.soc0))    # state of charge, 0..1
        self.current_a = 0.0                          # the last step's current (A, > 0 discharging)

    def step(self, current_a: float, dt_s: float) -> None:
        """Draw ``current_a`` (A; negative charges) for ``dt_s`` (s)."""
        if not dt_s >= 0.0:
            raise ValueError(f"battery dt must be >= 0 s, got {dt_s}")
        self.current_a = float(current_a)
        drawn_ah = self.current_a * dt_s / 3600.0
        self.soc = min(1.0, max(0.0, self.soc - drawn_ah / self.config.capacity_ah))

    @property
    def open_circuit_v(self) -> float:
        """Open-circuit voltage (V), linear in soc between the per-cell empty and full voltages."""
        c = self.config
        return c.cells * (c.v_empty_per_cell + self.soc * (c.v_full_per_cell - c.v_empty_per_cell))

    @property
    def voltage_v(self) -> float:
        """Terminal voltage (V) under the last current: open circuit minus I R, at least 0."""
        return max(0.0, self.open_circuit_v - self.current_a * self.config.internal_ohm)


def thruster_current_a(thrust_n: float, max_forward_n: float, max_reverse_n: float,
                       voltage_v: float = T200_NOMINAL_V) -> float:
    """Supply current (A) of one T200-class thruster delivering ``thrust_n`` (N; < 0 reverse).

    A rough model, not a motor model: 0.1 A idle, rising like (|f| / f_max)^1.5 to 24 A at full
    thrust at 16 V, f_max being ``max_forward_n`` or ``max_reverse_n`` (both > 0) by the sign of
    the thrust. The thrust is given, so the shaft power is too: the current scales with
    16 V / ``voltage_v`` (a sagging pack draws more for the same thrust).
    """
    limit = max_forward_n if thrust_n >= 0.0 else max_reverse_n
    fraction = min(1.0, abs(thrust_n) / limit)
    # math.pow: native when compiled, and float ** exactly for a fraction in [0, 1]
    load_a = (T200_FULL_CURRENT_A - T200_IDLE_CURRENT_A) * math.pow(fraction, 1.5)
    return T200_IDLE_CURRENT_A + load_a * T200_NOMINAL_V / max(_MIN_VOLTAGE_V, voltage_v)
