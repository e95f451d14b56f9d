"""The power module: the pack behind every thruster path (hil, CAN, serial), its voltage sagging
under the thrusters' draw, the current and the charge consumed. On the vehicle the sensor board
reads it; here it goes to the autopilot as BATTERY_STATUS on the lockstep link
(docs/sitl_protocol.md) and feeds the ESCs' and the thruster board's voltage.
"""
from __future__ import annotations

from autopilot.messages import PowerSample
from sitl.battery import Battery, BatteryConfig, thruster_current_a


class PowerModule:
    def __init__(self, thrusters, battery: BatteryConfig | None = None):
        self.thrusters = thrusters                      # sitl.thrusters.ThrusterArray
        self.battery = Battery(battery or BatteryConfig())
        self._limits = [(t.curve.max_forward_n, t.curve.max_reverse_n)
                        for t in thrusters.frame.thrusters]
        self.consumed_mah = 0.0
        self.sag_v = 0.0           # a fault (scenario ``faults: battery_sag``): a failed cell

    @property
    def voltage_v(self) -> float:
        return max(0.0, self.battery.voltage_v - self.sag_v)

    def currents_a(self) -> list[float]:
        """The thrusters' draw at the present voltage, that voltage taken no lower than half
        the open-circuit one (the most power a resistive source gives: below it the ESCs'
        constant-power draw would collapse the pack to 0 V for good; a healthy pack is never
        there, so this changes nothing then)."""
        v = max(self.voltage_v, 0.5 * max(0.0, self.battery.open_circuit_v - self.sag_v))
        return [thruster_current_a(f, fwd, rev, v)
                for f, (fwd, rev) in zip(self.thrusters.thrust_n, self._limits)]

    def step(self, dt_s: float) -> list[float]:
        """Draw the tick's current (the thrusters' now); each thruster's current."""
        currents = self.currents_a()
        total = sum(currents)
        self.battery.step(total, dt_s)
        self.consumed_mah += total * dt_s / 3.6
        return currents

    def sample(self) -> PowerSample:
        return PowerSample(self.voltage_v, self.battery.current_a, self.consumed_mah)
