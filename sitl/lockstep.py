"""The lockstep loop of the simulator process (sitl/main.py runs it): per tick, the sensor
bundle out, the autopilot's HIL_ACTUATOR_CONTROLS echoing the tick's time back, then the
world advanced under the tick's commands (DESIGN 1). Compiled (config/compiled.py): it turns
every tick of every SITL run.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from autopilot.protocol.sitl_link import echo_sequence
from sitl.link import LockstepServer
from sitl.metrics import RecentSamples
from sitl.thruster_ports import HilPort
from sitl.world import TickLog, World, WorldTicks, log

GIVE_UP_EXIT = 3
RESEND_S = 0.5               # re-send a tick's bundle after this long without its reply
SPIN_S = 0.005                # --speedup max: poll for the reply this long before sleeping


class Lockstep:
    def __init__(self, world: World, server: LockstepServer, speedup: float | None,
                 give_up_s: float, duration_s: float, port=None, tick_log=None):
        self.world = world
        self.server = server
        self.port: Any = port if port is not None else HilPort()   # HilPort, CanPort, SerialPort
        self.log = tick_log or TickLog(len(world.thrusters.thrust_n))   # default: keeps none
        self.ticker = WorldTicks(world, server.mav, self.port, self.log, self._sensor_silence)
        self.enc = self.ticker.enc
        self.round_trip_s = RecentSamples()      # bundle sent -> the tick's command in hand
        self.bundle_s = RecentSamples()          # the tick's sensors sampled and encoded
        self.advance_s = RecentSamples()         # the world advanced over the tick
        self.wrong_echoes = 0
        self.speedup = speedup
        self.give_up_s = give_up_s
        self.duration_s = duration_s
        self.watch = _nothing            # called every tick and while waiting: may raise
        self.ticks = 0
        self.stalls = 0
        self.first_reply: float | None = None     # wall time the loop started to turn
        self.spin_s = SPIN_S if speedup is None else 0.0

    def _wait_for_autopilot(self, since: float) -> bool:
        """Block until an autopilot connects; False if it gave up."""
        log(f"waiting for the autopilot on tcp 127.0.0.1:{self.server.port} "
            f"(t = {self.world.time_s:.3f} s)")
        while not self.server.accept(0.05 if self.port.external else 1.0):
            self.watch()
            if self.port.external:      # the autopilot opens its thruster bus first
                self.port.service(self.world.time_s)
            if self.give_up_s > 0 and time.monotonic() - since > self.give_up_s:
                log(f"no autopilot for {self.give_up_s:g} s: giving up")
                return False
        if self.server.connections > 1:
            log(f"autopilot reconnected: re-syncing at t = {self.world.time_s:.3f} s")
        return True

    def _exchange(self, bundle: bytes, t_us: int):
        """Send the tick's bundle and wait for the matching HIL_ACTUATOR_CONTROLS; None: give
        up. The thruster bus (CAN, serial) is served meanwhile."""
        silent_since = time.monotonic()
        said = False
        resent = 0
        while True:
            self.watch()
            if not self.server.connected:
                if not self._wait_for_autopilot(silent_since):
                    return None
                silent_since = time.monotonic()
            if not self.server.send(bundle):
                continue
            self.ticker.while_waiting()
            while self.server.connected:
                self.watch()
                msgs = self.server.receive(1.0, self.spin_s, self.port.fds())
                if msgs is None:
                    log("autopilot disconnected")
                    break
                if self.port.external and not msgs:     # woken by the thruster bus (with
                    self.port.service(t_us * 1e-6)        # the reply: wait_for serves it)
                for m in msgs:
                    if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == t_us:
                        if said:
                            log("autopilot answering again")
                        return m
                if not msgs:
                    waited = time.monotonic() - silent_since
                    if waited > RESEND_S * (resent + 1):
                        # A reply lost in a corrupted frame: ask again (the autopilot answers
                        # a repeated tick from its last output, without stepping again).
                        resent += 1
                        self.server.send(bundle)
                    if not said and waited > 2.0:
                        log(f"autopilot not answering at t = {t_us / 1e6:.3f} s: waiting")
                        said = True
                        self.stalls += 1
                    if self.give_up_s > 0 and waited > self.give_up_s:
                        log(f"autopilot silent for {self.give_up_s:g} s: giving up")
                        return None

    def _commands(self, reply, t: float, n: int) -> list[float]:
        """The tick's thruster commands: the echo's values (HIL), or what the ESCs / board
        drive once the command the echo names has reached them."""
        port = self.port
        if not port.external:
            return port.commands(reply.controls[:n])
        seq = echo_sequence(reply.flags)
        if seq is None:
            self.wrong_echoes += 1
            if self.wrong_echoes == 1:
                log("the autopilot sends its commands in HIL_ACTUATOR_CONTROLS, but the "
                    "thrusters are on the bus (run it with the same --thrusters): they stay "
                    "at zero")
        elif not port.wait_for(seq, t, self.spin_s) and port.unmatched == 1:
            log(f"thruster command {seq} not seen on the bus at t = {t:.3f} s: the ESCs "
                "keep their last command (250 ms watchdog)")
        return port.commands(t)

    def link_figures(self) -> dict:
        """Wall-time figures of the lockstep exchange (us): bundle sent -> the tick's command
        in hand, and for a thruster bus the wait from the echo to the command on the bus."""
        out = {"round_trip_us_median": _percentile_us(self.round_trip_s, 50),
               "round_trip_us_p99": _percentile_us(self.round_trip_s, 99),
               "round_trip_us_mean": _mean_us(self.round_trip_s),
               "bundle_us_mean": _mean_us(self.bundle_s),
               "advance_us_mean": _mean_us(self.advance_s),
               "wrong_echoes": self.wrong_echoes}
        if self.enc.clipped:                      # a world beyond the wire's ranges
            out["wire_clipped"] = self.enc.clipped
        if self.port.external:
            out.update({"bus_wait_us_median": _percentile_us(self.port.late_s, 50),
                        "bus_wait_us_p99": _percentile_us(self.port.late_s, 99),
                        "unmatched_ticks": self.port.unmatched,
                        "battery_v": self.port.battery.voltage_v})
        return out

    def _apply_faults(self, t: float) -> None:
        self.ticker.apply_faults(t)

    @property
    def scenario_faults(self) -> list:
        return self.ticker.scenario_faults

    def _sensor_silence(self, t: float, for_s: float) -> None:
        """A hung sensor board: no bundle for ``for_s`` wall seconds (the bus still served)."""
        log(f"t = {t:.3f} s: sensor link silent for {for_s:g} s (wall)")
        end = time.monotonic() + for_s
        while time.monotonic() < end:
            if self.port.external:
                self.port.service(t)
            time.sleep(0.01)
        log(f"t = {t:.3f} s: sensor link sending again")

    def run(self) -> int:
        world = self.world
        n = len(world.thrusters.thrust_n)
        wall0 = time.monotonic()
        sim0 = world.time_s
        while world.time_s < self.duration_s - 1e-9:
            t = world.time_s
            start = time.perf_counter()
            bundle, t_us = self.ticker.bundle()      # the faults due at t applied
            stalled = time.monotonic()
            sent = time.perf_counter()
            self.bundle_s.append(sent - start)
            reply = self._exchange(bundle, t_us)
            if reply is None:
                return GIVE_UP_EXIT
            commands = self._commands(reply, t, n)
            if self.first_reply is None:           # the loop's wall time starts here
                self.first_reply = time.monotonic()
            else:                                  # the first waited for the autopilot's start
                self.round_trip_s.append(time.perf_counter() - sent)
            if time.monotonic() - stalled > 1.0:      # do not race to catch up after a stall
                wall0, sim0 = time.monotonic(), t
            start = time.perf_counter()
            self.ticker.advance(commands)
            self.advance_s.append(time.perf_counter() - start)
            self.ticks += 1
            if self.speedup is not None:
                ahead = (world.time_s - sim0) / self.speedup - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
        return 0


def _percentile_us(samples_s: RecentSamples, q: float) -> float | None:
    """A percentile of the last ticks' figure (RecentSamples: the whole run up to 65536 ticks)."""
    return float(np.percentile(samples_s.values(), q) * 1e6) if len(samples_s) else None


def _mean_us(samples_s: RecentSamples) -> float | None:
    return float(np.mean(samples_s.values()) * 1e6) if len(samples_s) else None


def _nothing() -> None:
    pass


