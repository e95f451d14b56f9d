"""The ground-station link under attack (issue 10, items 1 and 3), against a real `rov-sitl`
run on 127.0.0.1:

    python -m benchmarks.link_attacks [--json] [--quick]

1. jamming: 1 kB/s of hostile datagrams (truncated MAVLink 1 and 2 frames, bad CRCs, ``fd ff``,
   oversize, random bytes) from another port while the real ground station sends COMMAND_LONG
   ARM / DISARM one after the other (each waits for its COMMAND_ACK, 2 s at most) and then
   uploads a 200-item mission: how many commands were acknowledged.
2. signing: the ground station gives the vehicle a key (SETUP_SIGNING); then unsigned and
   wrong-key ARM, SET_MODE, PARAM_SET and MISSION_COUNT from the station's own sysid; anything
   that took effect is counted (an armed HEARTBEAT, a mode change, the PARAM_VALUE echo, a
   MISSION_REQUEST, a COMMAND_ACK); then signed PARAM_SETs, each waiting for its echo.
3. spoofed senders: HEARTBEATs from ``--senders`` new ports (one each, over ~10 s) to an
   unsigned vehicle: the autopilot's CPU (utime + stime from /proc) idle, during the flood and
   from 30 s after it (when the learned peers have expired).

Every figure is printed; none is asserted (tests/test_link_attacks.py asserts the behaviour).
The processes started here are stopped on the way out.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from pymavlink import mavutil  # noqa: E402

from autopilot.protocol import signing as wire  # noqa: E402

MAV = mavutil.mavlink
ARM = MAV.MAV_CMD_COMPONENT_ARM_DISARM
ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ hostile datagrams
def hostile_datagrams(rng: random.Random):
    """An endless mix of what garbage on a link looks like, one datagram each."""
    mav = MAV.MAVLink(None, 77, 1)
    good = [MAV.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0),
            MAV.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 123.0, 9)]
    while True:
        msg = rng.choice(good)
        v2 = bytearray(msg.pack(mav))
        v1 = bytearray(msg.pack(mav, force_mavlink1=True))
        bad_crc = bytearray(v2)
        bad_crc[-1] ^= 0xFF
        kind = rng.choices(range(6), weights=(3, 3, 2, 6, 1, 2))[0]
        yield bytes([v2[:rng.randrange(1, len(v2))], v1[:rng.randrange(1, len(v1))], bad_crc,
                     b"\xfd\xff", b"\xfd\xff" + bytes(rng.randrange(256) for _ in range(600)),
                     bytes(rng.randrange(256) for _ in range(rng.randrange(1, 120)))][kind])


class Jammer(threading.Thread):
    """Sends ``hostile_datagrams`` to ``target`` at ``bytes_per_s`` from a port of its own."""

    def __init__(self, target, bytes_per_s: float = 1000.0, seed: int = 5):
        super().__init__(daemon=True)
        self.target, self.rate = target, bytes_per_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gen = hostile_datagrams(random.Random(seed))
        self.sent_bytes = self.sent = 0
        self.running = True
        self.lock = threading.Lock()          # send_one is called from the test's thread too

    def run(self):
        start = time.monotonic()
        while self.running:
            if self.sent_bytes > self.rate * (time.monotonic() - start):
                time.sleep(0.005)
                continue
            self.send_one()

    def send_one(self) -> None:
        with self.lock:
            data = next(self.gen)
        try:
            self.sock.sendto(data, self.target)
        except OSError:
            pass
        self.sent_bytes += len(data)
        self.sent += 1

    def stop(self):
        self.running = False
        self.join(2.0)
        self.sock.close()


# ------------------------------------------------------------------ the vehicle and a GCS
def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Vehicle:
    """`rov-sitl --scenario default` with its state in ``state``, telemetry to ``peer_port``."""

    def __init__(self, state: Path, peer_port: int, log: Path, speedup: str = "4"):
        self.state = state
        cmd = [sys.executable, "-m", "sitl.launcher", "--scenario", "default", "--speedup",
               speedup, "--duration", "3000", "--log", str(log), "--state", str(state),
               "--gcs-peer", f"127.0.0.1:{peer_port}"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True, cwd=ROOT)

    def autopilot_pid(self) -> int | None:
        for pid in os.listdir("/proc"):
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except (OSError, ValueError):
                continue
            if b"autopilot.main" in cmd and str(self.state).encode() in cmd:
                return int(pid)
        return None

    def stop(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGINT)
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        except ProcessLookupError:
            pass


class Gcs:
    """A pymavlink ground station listening on ``port``, its HEARTBEAT at 2 Hz on ``pump``."""

    def __init__(self, port: int, sysid: int = 255):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=sysid,
                                               source_component=190)
        self.last_beat = 0.0

    def beat(self) -> None:
        if time.monotonic() - self.last_beat > 0.5:
            self.last_beat = time.monotonic()
            self.conn.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def wait(self, kind, timeout_s: float, cond=lambda m: True):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.beat()
            m = self.conn.recv_match(type=kind, blocking=True, timeout=0.1)
            if m is not None and m.get_srcSystem() == 1 and cond(m):
                return m
        return None

    def connect(self, timeout_s: float = 60.0) -> tuple[str, int]:
        """Wait for the vehicle; its address (where attackers aim)."""
        if self.wait("HEARTBEAT", timeout_s) is None:
            raise RuntimeError("no HEARTBEAT from the vehicle")
        self.conn.target_system, self.conn.target_component = 1, 1
        return next(iter(self.conn.clients))            # udpin: who spoke to us

    def command(self, command: int, p1: float, timeout_s: float = 2.0):
        self.conn.mav.command_long_send(1, 1, command, 0, p1, 0, 0, 0, 0, 0, 0)
        return self.wait("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def set_param(self, name: bytes, value: float, timeout_s: float = 2.0):
        self.conn.mav.param_set_send(1, 1, name, value, MAV.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE", timeout_s,
                         lambda m: m.param_id == name.decode() and abs(m.param_value - value)
                         < 1e-3)

    def close(self) -> None:
        self.conn.close()


def acked_commands(gcs: Gcs, n: int, before=lambda: None) -> int:
    """ARM / DISARM alternately, one at a time, ending disarmed: how many were acknowledged.
    ``before`` runs before each (a burst of garbage, say)."""
    acked = 0
    for i in range(n):
        before()
        acked += gcs.command(ARM, 1.0 if i % 2 == 0 and i < n - 1 else 0.0) is not None
    return acked


def install_key(gcs: Gcs, key: bytes, timeout_s: float = 5.0):
    """SETUP_SIGNING, then sign: the vehicle's STATUSTEXT answer (None if none came)."""
    wire.send_key(gcs.conn, key, time.time())
    said = gcs.wait("STATUSTEXT", timeout_s, lambda m: "igning" in m.text)
    wire.setup_signing(gcs.conn, key, time.time())
    return said


# ------------------------------------------------------------------ the scenarios
def survey(n: int, home=(36.07, 120.38)) -> list:
    """``n`` mission items around config/scenarios/default.yaml's home (item 0 is home)."""
    from gcs_scripts.mission_files import MissionItem
    rows = [(0.0, 0.0, 0.0)] + [(1e-5 * (k % 10), 1e-5 * (k // 10), -2.0) for k in range(1, n)]
    return [MissionItem(k, 0, 3 if k else 0, 16, x=round(home[0] + dlat, 7),
                        y=round(home[1] + dlon, 7), z=z) for k, (dlat, dlon, z) in
            enumerate(rows)]


def _session(tmp: Path, speedup: str = "4"):
    port = free_udp_port()
    gcs = Gcs(port)
    vehicle = Vehicle(tmp / "state", port, tmp / "log", speedup)
    try:
        address = gcs.connect()
    except RuntimeError:
        vehicle.stop()
        gcs.close()
        raise
    return vehicle, gcs, address


def jamming(tmp: Path, n_commands: int, mission_items: int) -> dict:
    from gcs_scripts import mission_transfer
    vehicle, gcs, address = _session(tmp)
    jammer = Jammer(address)
    jammer.start()
    try:                                 # 1 kB/s, and 3 hostile datagrams before each command
        acked = acked_commands(gcs, n_commands, lambda: [jammer.send_one() for _ in range(3)])
        upload = (mission_transfer.upload(gcs.conn, survey(mission_items), timeout_s=0.5,
                                        retries=10) if mission_items else None)
    finally:
        jammer.stop()
        vehicle.stop()
        gcs.close()
    return {"commands": n_commands, "acknowledged": acked, "hostile_datagrams": jammer.sent,
            "hostile_bytes": jammer.sent_bytes, "mission_items": mission_items,
            "mission_upload": upload}


def _effects(gcs: Gcs, seconds: float) -> int:
    """Messages showing that a refused command took effect, heard within ``seconds``."""
    seen, deadline = 0, time.monotonic() + seconds
    while time.monotonic() < deadline:
        gcs.beat()
        m = gcs.conn.recv_match(blocking=True, timeout=0.1)
        if m is None or m.get_srcSystem() != 1:
            continue
        kind = m.get_type()
        seen += (kind in ("COMMAND_ACK", "MISSION_REQUEST", "MISSION_REQUEST_INT")
                 or (kind == "PARAM_VALUE" and m.param_id == "WPNAV_SPEED")
                 or (kind == "HEARTBEAT" and bool(m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)))
    return seen


def _attacks(key: bytes | None):
    """A packer as sysid 255 (the real station's), unsigned (``key`` None) or signed with
    ``key``, and the four commands it sends: ARM, SET_MODE, PARAM_SET, MISSION_COUNT."""
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    if key is not None:
        wire.setup_signing(conn, key, time.time())
    msgs = [conn.mav.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0),
            conn.mav.set_mode_encode(1, 1, 19),
            conn.mav.param_set_encode(1, 1, b"WPNAV_SPEED", 123.0, 9),
            conn.mav.mission_count_encode(1, 1, 5, 0)]
    return conn, msgs


def _flood(target, key: bytes | None, n: int) -> float:
    conn, msgs = _attacks(key)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    for i in range(n):
        sock.sendto(msgs[i % 4].pack(conn.mav), target)
        if i % 200 == 199:
            time.sleep(0.05)                 # ~4,000 a second: the socket buffer keeps up
    sock.close()
    conn.close()
    return time.monotonic() - start


def signing(tmp: Path, n_refused: int, n_signed: int) -> dict:
    vehicle, gcs, address = _session(tmp)
    out: dict = {}
    try:
        said = install_key(gcs, wire.key_from_passphrase("link_attacks benchmark"))
        out["setup_answer"] = said.text if said else None
        gcs.wait("HEARTBEAT", 5.0)
        for name, key in (("unsigned", None), ("wrong_key", wire.key_from_passphrase("x"))):
            seconds = _flood(address, key, n_refused)
            out[name] = {"sent": n_refused, "seconds": round(seconds, 2),
                         "took_effect": _effects(gcs, 2.0)}
        good = sum(gcs.set_param(b"WPNAV_SPEED", 50.0 + (i % 2)) is not None
                   for i in range(n_signed))
        out["signed"] = {"sent": n_signed, "accepted": good}
    finally:
        vehicle.stop()
        gcs.close()
    return out


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_share(pid: int, seconds: float, during=None) -> float:
    start, t0 = _cpu_s(pid), time.monotonic()
    if during is not None:
        during()
    time.sleep(max(0.0, seconds - (time.monotonic() - t0)))
    return round((_cpu_s(pid) - start) / (time.monotonic() - t0), 3)


def spoofed(tmp: Path, senders: int, window_s: float = 10.0) -> dict:
    vehicle, gcs, address = _session(tmp)
    try:
        pid = vehicle.autopilot_pid()
        stop = threading.Event()

        def keep_beating():
            while not stop.is_set():
                gcs.beat()
                time.sleep(0.1)
        pump = threading.Thread(target=keep_beating, daemon=True)
        pump.start()                         # the real GCS keeps beating meanwhile
        idle = _cpu_share(pid, window_s)
        beat = MAV.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(MAV.MAVLink(None, 200, 1))

        def flood():
            for i in range(senders):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.sendto(beat, address)
                s.close()
                if i % 100 == 99:
                    time.sleep(window_s / senders * 100)
        during = _cpu_share(pid, window_s, flood)
        time.sleep(30.0)
        after = _cpu_share(pid, window_s)
        stop.set()
        pump.join()
    finally:
        vehicle.stop()
        gcs.close()
    return {"senders": senders, "cpu_idle": idle, "cpu_during_flood": during,
            "cpu_30s_after": after, "during_over_idle": round(during / max(idle, 1e-3), 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="small counts, no spoofed senders")
    ap.add_argument("--senders", type=int, default=10_000)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="link-attacks-") as tmp:
        tmp = Path(tmp)
        n = (100, 0, 500, 50) if args.quick else (1000, 200, 10_000, 1000)
        result = {"jamming": jamming(tmp / "j", n[0], n[1]),
                  "signing": signing(tmp / "s", n[2], n[3])}
        if not args.quick:
            result["spoofed_senders"] = spoofed(tmp / "p", args.senders)
    print(json.dumps(result, indent=None if args.json else 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
