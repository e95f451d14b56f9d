"""The in-process runner's tick (campaign/runner.py): the SITL's bundle through the autopilot's
parser into its ``Runtime``, the answer through the SITL's parser into the thrusters, the world
advanced; nothing between the two sides but bytes in memory. Compiled with the modules it
drives (config/compiled.py), so its calls into them are native: a campaign makes ~10^4 of
these ticks a run.
"""
from __future__ import annotations

import math
from typing import Any, Final, Sequence

import numpy as np

from autopilot.protocol.frames import parse
from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.protocol.sitl_link import encode_actuators
from autopilot.protocol.transport import new_parser
from autopilot.runtime import Pipeline, RunLog, Runtime
from sitl.hil_port import HilPort
from sitl.launcher import AP_COLUMNS, TRUTH_COLUMNS
from sitl.world import TickLog, World, WorldTicks

_ANSWER: Final = mavlink.MAVLink_hil_actuator_controls_message
NAN3 = (math.nan, math.nan, math.nan)       # no reference (MANUAL): logged as NaN
# the rows below are built in this order
assert TRUTH_COLUMNS == ("t", "x", "y", "z")
assert AP_COLUMNS == ("t", "x_d", "y_d", "z_d", "x", "y", "z", "saturated", "iter_us")


class MemoryLink:
    """The autopilot's end of the link, in memory: ``HilOutput`` encodes its answer here."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.connected = True
        self.mav = new_parser(sysid, compid)
        self.outbox: list[bytes] = []

    def send_actuators(self, time_usec: int, controls: Any, mode: int, flags: int) -> None:
        self.outbox.append(encode_actuators(self.mav, time_usec, controls, mode, flags))

    def take(self) -> bytes:
        out = b"".join(self.outbox)
        self.outbox = []
        return out


class TruthRows(TickLog):
    """The SITL's tick log in memory, only the columns the figures read (``TRUTH_COLUMNS``):
    a row of 4 instead of ~40 built and cut at every tick."""

    def __init__(self, n_thrusters: int) -> None:
        super().__init__(n_thrusters)
        self.rows: list[tuple[float, float, float, float]] = []

    def add(self, world: World, commands: Sequence[float], state: tuple | None = None) -> None:
        self.count += 1
        x = world.plant.x
        self.rows.append((world.time_s, x[0], x[1], x[2]))

    def columns(self) -> dict[str, np.ndarray]:
        return _columns(self.rows, TRUTH_COLUMNS)


class FigureRows(RunLog):
    """The autopilot's run log in memory, only the columns the figures read (``AP_COLUMNS``)."""

    def __init__(self, n_thrusters: int) -> None:
        super().__init__(n_thrusters)
        self.rows: list[tuple[float, ...]] = []

    def add(self, t: float, p: Pipeline, cost_us: float, answer_us: float = math.nan) -> None:
        self.count += 1
        eta = p.estimate.state.eta
        ref = p.ref
        x_d, y_d, z_d = (ref.eta_d[0], ref.eta_d[1], ref.eta_d[2]) if ref is not None else NAN3
        self.rows.append((t, x_d, y_d, z_d, eta[0], eta[1], eta[2],
                          float(p.allocation.saturated), cost_us))

    def columns(self) -> dict[str, np.ndarray]:
        return _columns(self.rows, AP_COLUMNS)


def _columns(rows: list, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    table = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    return {n: table[:, i].copy() for i, n in enumerate(names)}


class SimClock:
    """The Runtime's tick clock in the runner: the simulated time (no wall clock)."""

    def __init__(self, world: World) -> None:
        self.world = world

    def __call__(self) -> float:
        return self.world.time_s


class MemoryLockstep:
    """The ticks of one run: ``ticker`` (the SITL's side), ``runtime`` (the autopilot's),
    ``port`` (the hil thrusters' commands), ``link`` (the autopilot's answers), ``ap_mav`` and
    ``sitl_mav`` (each side's parser)."""

    def __init__(self, ticker: WorldTicks, runtime: Runtime, port: HilPort, link: MemoryLink,
                 ap_mav: Any, sitl_mav: Any) -> None:
        self.ticker = ticker
        self.runtime = runtime
        self.port = port
        self.link = link
        self.ap_mav = ap_mav
        self.sitl_mav = sitl_mav
        self.n = ticker.world.thrusters.count
        self.ticks = 0
        self.bad_bytes = 0

    def tick(self) -> None:
        """One lockstep tick: the bundle through the parser into the Runtime, its answer
        through the parser into the thrusters, the world advanced."""
        bundle, t_us = self.ticker.bundle()
        msgs, bad = parse(self.ap_mav, bundle)
        runtime = self.runtime
        for m in msgs:
            runtime.handle(m)
        replies, bad_back = parse(self.sitl_mav, self.link.take())
        self.bad_bytes += bad + bad_back
        reply: Any = None
        for m in replies:
            if isinstance(m, _ANSWER) and m.time_usec == t_us:
                reply = m
                break
        if reply is None:
            raise RuntimeError(f"the autopilot did not answer the tick at {t_us} us")
        self.ticker.advance(self.port.commands(reply.controls[:self.n]))
        self.ticks += 1

    def run_until(self, end_s: float) -> None:
        """Tick until the world's time reaches ``end_s``."""
        world = self.ticker.world
        while world.time_s < end_s - 1e-9:
            self.tick()
