"""The launcher's scripted ground station, for the ``gcs_silent`` and ``pilot_silent`` faults
(issue 11, sitl/scenario.py): a pymavlink GCS (sysid 255, MAV_TYPE_GCS) on the autopilot's
ground-station link that goes quiet when the scenario says so.

It listens on a free UDP port of 127.0.0.1 (the launcher adds it to the autopilot's
``--gcs-peer`` list) and answers the address the telemetry comes from. It sends HEARTBEAT at
1 Hz and, when the scenario has a ``pilot_silent`` fault, MANUAL_CONTROL with neutral sticks
(x = y = r = 0, z = 500, as QGroundControl) at 10 Hz. Both are paced on the wall clock, as a
real ground station is; the faults' windows are on the simulated clock, read from the vehicle's
own ATTITUDE/... ``time_boot_ms`` (the sensor time of the lockstep tick). ``gcs_silent`` stops
everything it sends: MANUAL_CONTROL counts as a heartbeat on ArduSub, so a GCS that kept its
sticks going would not be lost.

A thread of the launcher, not a process: it dies with the launcher whatever kills it.
"""
from __future__ import annotations

import sys
import threading
import time

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from pymavlink import mavutil

from autopilot.protocol.lifeline import write_line

GCS_FAULTS = ("gcs_silent", "pilot_silent")
HEARTBEAT_PERIOD_S = 1.0
MANUAL_PERIOD_S = 0.1
VEHICLE_SYSID = 1
POLL_S = 0.01


def say(msg: str) -> None:
    write_line(sys.stderr, f"[gcs] {msg}")


def _what(kind: str) -> str:
    return "heartbeat" if kind == "gcs_silent" else "manual control"


class ScriptedGcs:
    """Start with ``start()``, stop with ``stop()``; ``peer``: where the autopilot must send."""

    def __init__(self, faults):
        self.faults = [f for f in faults if f.kind in GCS_FAULTS]
        self.sticks = any(f.kind == "pilot_silent" for f in self.faults)
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                               source_component=190)
        self.peer = f"127.0.0.1:{self.conn.port.getsockname()[1]}"
        self.sim_s: float | None = None            # the vehicle's clock, as last heard
        self._said: set = set()                    # (fault index, "start" | "end") logged
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name="scripted-gcs", daemon=True)

    @classmethod
    def for_scenario(cls, scenario) -> "ScriptedGcs | None":
        """A ground station when the scenario silences one, else None (nothing changes)."""
        if not any(f.kind in GCS_FAULTS for f in scenario.faults):
            return None
        return cls(scenario.faults)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.conn.close()

    def _run(self) -> None:
        next_beat = next_sticks = 0.0
        while not self._halt.wait(POLL_S):
            self._read()
            if self.sim_s is None:
                continue                           # no vehicle heard yet: nowhere to send
            self._log_windows()
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + HEARTBEAT_PERIOD_S
                if not self.silent("gcs_silent"):
                    self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                                 mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.sticks and now >= next_sticks:
                next_sticks = now + MANUAL_PERIOD_S
                if not (self.silent("gcs_silent") or self.silent("pilot_silent")):
                    self.conn.mav.manual_control_send(VEHICLE_SYSID, 0, 0, 500, 0, 0)

    def _read(self) -> None:
        """Drain the socket; the newest ``time_boot_ms`` of the vehicle is the sim time."""
        while (m := self.conn.recv_match(blocking=False)) is not None:
            if m.get_srcSystem() == VEHICLE_SYSID and hasattr(m, "time_boot_ms"):
                self.sim_s = m.time_boot_ms / 1000.0

    def silent(self, kind: str) -> bool:
        return any(f.kind == kind and f.active(self.sim_s) for f in self.faults)

    def _log_windows(self) -> None:
        """One line when each fault starts and one when it ends, as the SITL's fault lines."""
        t = self.sim_s
        for i, f in enumerate(self.faults):
            if f.active(t) and (i, "start") not in self._said:
                self._said.add((i, "start"))
                span = f"for {f.for_s:g} s" if f.for_s > 0 else "to the end"
                say(f"t = {t:.3f} s: {_what(f.kind)} silent {span}")
            elif (i, "start") in self._said and not f.active(t) and (i, "end") not in self._said:
                self._said.add((i, "end"))
                say(f"t = {t:.3f} s: {_what(f.kind)} back")
