"""HIL output: HIL_ACTUATOR_CONTROLS back to the SITL, echoing the sensor time (lockstep)."""
from __future__ import annotations

from typing import Sequence

MODE_ARMED = 128          # MAV_MODE_FLAG_SAFETY_ARMED, as PX4 sets it
FLAG_LOCKSTEP = 1         # HIL_ACTUATOR_CONTROLS.flags bit 0: the simulation runs in lockstep


class HilOutput:
    def __init__(self, link, n_thrusters: int):
        self.link = link
        self.n = n_thrusters
        self.last_time_s = 0.0

    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        controls = [0.0] * 16
        if armed:
            controls[:self.n] = [float(c) for c in commands[:self.n]]
        self.last_time_s = time_s
        self.link.send_actuators(int(round(time_s * 1e6)), controls,
                                 MODE_ARMED if armed else 0, FLAG_LOCKSTEP)

    def stop(self) -> None:
        self.send(self.last_time_s, [0.0] * self.n, armed=False)
