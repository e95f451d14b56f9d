"""HIL output: HIL_ACTUATOR_CONTROLS back to the SITL, echoing the sensor time (lockstep); and
the echo that goes with a thruster bus (CAN, serial) when the SITL stands in for the ESCs."""
from __future__ import annotations

from typing import Sequence

from autopilot.protocol.sitl_link import MODE_ARMED, NAN16, echo_flags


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
                                 MODE_ARMED if armed else 0, echo_flags())

    def stop(self) -> None:
        self.send(self.last_time_s, [0.0] * self.n, armed=False)

    def poll(self, now_s: float) -> None:
        """Nothing comes back on this path."""

    def reports(self, now_s: float) -> None:
        return None

    def reset_faults(self) -> None:
        pass


class EchoedOutput:
    """A bus output (CAN, serial) plus, per tick, the lockstep echo naming the command's bus
    sequence number, without the values: the SITL takes those from its simulated ESCs. On a
    vehicle the sensor link's ``send_actuators`` writes nothing, so this is the bus alone."""

    def __init__(self, output, link):
        self.output = output
        self.link = link

    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        self.output.send(time_s, commands, armed)
        flags = echo_flags(self.output.last_sequence)
        self.link.send_actuators(int(round(time_s * 1e6)), NAN16, MODE_ARMED if armed else 0,
                                 flags)

    def stop(self) -> None:
        self.output.stop()

    def poll(self, now_s: float) -> None:
        self.output.poll(now_s)

    def reports(self, now_s: float):
        return self.output.reports(now_s)

    def reset_faults(self) -> None:
        self.output.reset_faults()
