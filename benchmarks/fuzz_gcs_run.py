"""The long form of benchmarks/fuzz_gcs.py: a real ``rov-sitl`` run at real time, its autopilot
reached over UDP on 127.0.0.1 by a real ground station (sysid 255) that sets SYSID_ENFORCE=1,
uploads a mission and reads everything back before and after a fuzz flood from another port."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

from autopilot.protocol.mavlink_dialect import mavlink
from benchmarks.fuzz_gcs import Fuzzer

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


class Gcs:
    """The commanding ground station: a UDP socket the autopilot sends its telemetry to."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, 255, 190)
        self.parser = mavlink.MAVLink(None, 255, 190)
        self.vehicle = None
        self.last_hb = None
        self.next_beat = 0.0

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.vehicle)

    def recv(self, timeout_s: float):
        """Messages from the vehicle until ``timeout_s``; keeps our heartbeat going."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.vehicle is not None and time.monotonic() > self.next_beat:
                self.next_beat = time.monotonic() + 0.5
                self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 0))
            try:
                data, addr = self.sock.recvfrom(65536)
            except (socket.timeout, BlockingIOError):
                continue
            self.vehicle = self.vehicle or addr
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1:
                    self.last_hb = m
                yield m

    def wait(self, kind: str, timeout_s: float, cond=lambda m: True):
        for m in self.recv(timeout_s):
            if m.get_type() == kind and cond(m):
                return m
        return None

    def ask(self, msg, kind: str, cond=lambda m: True, tries: int = 10):
        for _ in range(tries):
            self.send(msg)
            got = self.wait(kind, 0.5, cond)
            if got is not None:
                return got
        raise RuntimeError(f"no {kind}")


def params(gcs: Gcs) -> dict:
    """Every parameter: the list stream, then the ones it lost read one by one by index."""
    gcs.send(gcs.mav.param_request_list_encode(1, 1))
    seen, count, end = {}, None, time.monotonic() + 10.0
    while (count is None or len(seen) < count) and time.monotonic() < end:
        for m in gcs.recv(0.2):
            if m.get_type() == "PARAM_VALUE":
                count, seen[m.param_index] = m.param_count, (m.param_id, m.param_value)
    for i in sorted(set(range(count or 0)) - set(seen)):
        m = gcs.ask(gcs.mav.param_request_read_encode(1, 1, b"", i), "PARAM_VALUE",
                    lambda m, i=i: m.param_index == i)
        seen[i] = (m.param_id, m.param_value)
    return dict(seen.values())


def download(gcs: Gcs) -> list:
    n = gcs.ask(gcs.mav.mission_request_list_encode(1, 1, 0), "MISSION_COUNT").count
    items = [gcs.ask(gcs.mav.mission_request_int_encode(1, 1, i, 0), "MISSION_ITEM_INT",
                     lambda m, i=i: m.seq == i) for i in range(n)]
    gcs.send(gcs.mav.mission_ack_encode(1, 1, 0, 0))
    return [(m.seq, m.frame, m.command, m.x, m.y, m.z) for m in items]


def upload(gcs: Gcs, home) -> None:
    lat, lon = int(home[0] * 1e7), int(home[1] * 1e7)
    items = [(i, 6 if i else 0, 16, 0, 1, 0, 0, 0, 0, lat + 200 * i, lon, -2.0 * i, 0)
             for i in range(4)]
    req = gcs.ask(gcs.mav.mission_count_encode(1, 1, len(items), 0), "MISSION_REQUEST_INT")
    while req is not None and req.get_type() == "MISSION_REQUEST_INT":
        gcs.send(gcs.mav.mission_item_int_encode(1, 1, *items[req.seq]))
        req = next((m for m in gcs.recv(2.0) if m.get_type() in ("MISSION_REQUEST_INT",
                                                                   "MISSION_ACK")), None)
    if req is None or req.type != 0:
        raise RuntimeError("mission upload failed")


def flood(gcs: Gcs, count: int, rate: float, seed: int) -> float:
    """``count`` fuzz packets at ``rate`` from another port; the achieved rate."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fuzz, batch = Fuzzer(seed), 25
    packets = [fuzz.packet() for _ in range(count)]
    start = time.monotonic()
    for k in range(0, count, batch):
        for p in packets[k:k + batch]:
            sock.sendto(p, gcs.vehicle)
        for _ in gcs.recv(0.0):
            pass
        ahead = start + (k + batch) / rate - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    sock.close()
    return count / (time.monotonic() - start)


def snapshot(gcs: Gcs) -> dict:
    gcs.wait("HEARTBEAT", 2.0, lambda m: m.get_srcSystem() == 1)
    hb = gcs.last_hb
    return {"mode": hb.custom_mode, "armed": bool(hb.base_mode & ARMED),
            "params": params(gcs), "mission": download(gcs)}


def run(args) -> dict:
    gcs = Gcs()
    duration = args.count / args.rate + 45.0
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", args.scenario,
                             "--speedup", "1", "--duration", f"{duration:.0f}", "--json",
                             "--gcs-peer", f"127.0.0.1:{gcs.port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            start_new_session=True)
    try:
        flying = gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcSystem() == 1
                          and m.custom_mode == 3 and m.base_mode & ARMED)
        if flying is None:                 # the scripted flight first: an upload before its
            raise RuntimeError("no vehicle flying AUTO")   # AUTO entry would fly our mission
        gcs.ask(gcs.mav.param_set_encode(1, 1, b"SYSID_ENFORCE", 1, 6), "PARAM_VALUE",
                lambda m: m.param_id == "SYSID_ENFORCE" and m.param_value == 1)
        upload(gcs, (36.07, 120.38))
        before = snapshot(gcs)
        rate = flood(gcs, args.count, args.rate, args.seed)
        after = snapshot(gcs)
        out, _ = proc.communicate(timeout=duration + 120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(30)
    figures = json.loads(out[out.index("{"):]) if "{" in out else {}
    return {"count": args.count, "rate_msg_s": round(rate, 1),
            "unchanged": before == after and after["mode"] == 3 and after["armed"],
            "mode": after["mode"], "armed": after["armed"], "params": len(after["params"]),
            "mission_items": len(after["mission"]), "run": figures}
