"""MAVProxy (the real one, headless) against a real rov-sitl at real time, driven as a user
types: it detects the vehicle, downloads every parameter (MAVLink FTP first: NAKed at once, then
PARAM_REQUEST_LIST), sets and shows WPNAV_SPEED, loads and lists a mission, changes modes with
ArduSub's names, arms, drives forward with `rc 5 1600` (RC_CHANNELS_OVERRIDE, seen back in
RC_CHANNELS) and disarms; never a "fence breach", never "Arming checks disabled".

Skipped without MAVProxy (the README's test command installs it). rov-sitl sends to a free UDP
port where MAVProxy listens (`--master=udpin:`). Every wait is bounded, and MAVProxy and the SITL run in process
groups of their own, killed in a ``finally``: the test cannot hang.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("MAVProxy")
from pymavlink import mavutil  # noqa: E402

from gcs_rig import Rig  # noqa: E402
from sitl_helpers import child_env, free_udp_port  # noqa: E402

WAIT_S = 20.0                          # any one answer; the whole connect takes ~2 s
HOME = (36.07, 120.38)                 # config/scenarios/default.yaml
# QGC WPL 110: home, then two waypoints 2 m deep (frame 3: GLOBAL_RELATIVE_ALT, up positive)
MISSION = "QGC WPL 110\n" + "".join(
    f"{seq}\t{int(seq == 0)}\t{0 if seq == 0 else 3}\t16\t0\t0.5\t0\t0\t{lat:.7f}\t{lon:.7f}"
    f"\t{0 if seq == 0 else -2}\t1\n"
    for seq, (lat, lon) in enumerate([HOME, (HOME[0] + 3e-5, HOME[1]),
                                      (HOME[0] + 3e-5, HOME[1] + 4e-5)]))


def _killpg(proc: subprocess.Popen, sig=signal.SIGKILL) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    """rov-sitl (default scenario, real time) sending to a free UDP port: the port."""
    tmp = tmp_path_factory.mktemp("mavproxy_sitl")
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--duration", "900", "--log", str(tmp),
                             "--gcs-peer", f"127.0.0.1:{port}"],
                            stdout=subprocess.DEVNULL, stderr=open(tmp / "sitl.err", "w"),
                            stdin=subprocess.DEVNULL, start_new_session=True, env=child_env())
    try:
        yield port
    finally:
        _killpg(proc, signal.SIGINT)           # the launcher stops its children on Ctrl-C


class MavProxy:
    """One mavproxy.py, its stdin a pipe (a user typing), its output in a file."""

    def __init__(self, port: int, workdir: Path, *extra: str):
        env = child_env()
        env.pop("DISPLAY", None)               # headless: no console, no map
        env["HOME"] = str(workdir)             # no ~/.mavproxy/mavinit.scr of the machine's
        self.log = workdir / "mavproxy.out"
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{port}",
             "--source-system", "255", *extra],
            cwd=workdir, env=env, stdin=subprocess.PIPE, stdout=open(self.log, "w"),
            stderr=subprocess.STDOUT, start_new_session=True, text=True)
        self.mark = 0                          # waits look at the output after this offset

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def type(self, line: str) -> None:
        self.mark = len(self.output())
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def wait(self, pattern: str, timeout: float = WAIT_S) -> float:
        """Seconds since start when ``pattern`` (a regex) appeared after the last command."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if re.search(pattern, self.output()[self.mark:]):
                return time.monotonic() - self.t0
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"MAVProxy: no {pattern!r} within {timeout:g} s\n{self.output()}")

    def until(self, line: str, pattern: str, timeout: float = WAIT_S) -> None:
        """Type ``line`` every second until its answer matches (a value not yet received)."""
        deadline = time.monotonic() + timeout
        while True:
            self.type(line)
            try:
                self.wait(pattern, 1.0)
                return
            except AssertionError:
                if time.monotonic() > deadline:
                    raise

    def close(self) -> None:
        _killpg(self.proc)


@pytest.fixture
def mavproxy(sitl, tmp_path):
    started: list[MavProxy] = []

    def start(*extra: str) -> MavProxy:
        started.append(MavProxy(sitl, tmp_path, *extra))
        return started[-1]
    try:
        yield start
    finally:
        for mp in started:
            mp.close()


def _param_count() -> int:
    return len(Rig().core.params)              # the default scenario's table, as rov-sitl's


def _connect(mp: MavProxy) -> tuple[float, float]:
    """Seconds to "Detected vehicle" and to every parameter received."""
    detected = mp.wait(r"Detected vehicle 1:1")
    n = _param_count()
    params = mp.wait(rf"Received {n} parameters")
    mp.wait(rf"Saved {n} parameters to mav\.parm")
    return detected, params


def _tlog(path: Path) -> list:
    conn = mavutil.mavlink_connection(str(path))
    out = []
    while (m := conn.recv_match()) is not None:
        out.append(m)
    return out


def test_headless_connect_downloads_every_parameter_after_an_ftp_nak(mavproxy, tmp_path):
    mp = mavproxy("--non-interactive")
    detected, params = _connect(mp)
    print(f"MAVProxy --non-interactive: vehicle detected {detected:.1f} s, "
          f"{_param_count()} parameters {params:.1f} s after start")
    assert params - detected < 5.0
    msgs = _tlog(tmp_path / "mav.tlog")
    ftp = [m for m in msgs if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    naks = [m for m in ftp if m.get_srcSystem() == 1 and m.payload[3] == 129]   # RspNak
    assert naks, "MAVProxy asked for @PARAM/param.pck over FTP; the vehicle must NAK it"
    # MAVProxy's FTP requests go unanswered only while the vehicle is not up yet; after the
    # first NAK it retries once and falls back on its next 1 Hz check, not an FTP timeout.
    listed = next(m for m in msgs if m.get_type() == "PARAM_REQUEST_LIST")._timestamp
    assert listed - naks[0]._timestamp < 3.0
    assert "fence breach" not in mp.output().lower()


def test_a_user_flies_the_vehicle_from_the_mavproxy_prompt(mavproxy, tmp_path):
    (tmp_path / "plan.waypoints").write_text(MISSION)
    mp = mavproxy()
    detected, params = _connect(mp)
    print(f"MAVProxy: vehicle detected {detected:.1f} s, parameters {params:.1f} s after start")

    mp.type("param set WPNAV_SPEED 1.5")       # ArduSub's unit is cm/s: out of 10..200
    mp.wait(r"WPNAV_SPEED 1\.5 refused")
    mp.wait(r"Failed to set WPNAV_SPEED")
    mp.type("param set WPNAV_SPEED 150")
    mp.until("param show WPNAV_SPEED", r"WPNAV_SPEED\s+150(\.0)?\b")

    mp.type("wp load plan.waypoints")
    mp.wait(r"Sent all 3 waypoints")
    mp.type("wp list")
    mp.wait(r"Requesting 3 waypoints")
    mp.wait(r"Saved 3 waypoints")

    mp.type("mode ALT_HOLD")
    mp.wait(r"Mode ALT_HOLD")
    mp.type("mode MANUAL")
    mp.wait(r"Mode MANUAL")
    mp.type("arm throttle")
    mp.wait(r"\bARMED")
    mp.type("rc 5 1600")                       # forward stick, RC_CHANNELS_OVERRIDE at 10 Hz
    mp.until("status RC_CHANNELS", r"chan5_raw : 1600\b")
    mp.until("status SERVO_OUTPUT_RAW", r"servo[1-8]_raw : (?!1500\b)1\d{3}\b")
    mp.type("rc 5 1500")
    mp.type("disarm")
    mp.wait(r"DISARMED")

    out = mp.output()
    assert "fence breach" not in out.lower()
    assert "Arming checks disabled" not in out
    assert "DO_SET_MODE: ACCEPTED" in out and "COMPONENT_ARM_DISARM: ACCEPTED" in out
