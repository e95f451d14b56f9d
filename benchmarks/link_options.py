"""The lockstep link's OS options, measured (issue 14 item 4): a two-process ping-pong of one
tick's bytes (the SITL's sensor bundle out, the autopilot's HIL_ACTUATOR_CONTROLS back) over

- TCP on 127.0.0.1 with TCP_NODELAY, the waiting side blocking in select (the vehicle's way),
  busy-polling, or spinning 200 us then blocking (what ``--speedup max`` does today);
- TCP without TCP_NODELAY, the bundle as one write or as one write per message (Nagle);
- a Unix-domain stream socket, blocking or spinning.

    python -m benchmarks.link_options [--ticks 20000] [--json]

Round trip per tick, median and p99 in microseconds. Nothing asserted: the figures are for the
note and for choosing the default (docs/performance.md).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import select
import socket
import sys
import tempfile
import time

import numpy as np

BUNDLE = (120, 52, 40, 33)          # HIL_SENSOR, HIL_STATE_QUATERNION, ... (bytes, measured)
REPLY = 81                          # HIL_ACTUATOR_CONTROLS
SPIN_S = 200e-6


def _wait(sock: socket.socket, mode: str) -> None:
    if mode == "poll":
        while not select.select([sock], [], [], 0.0)[0]:
            pass
        return
    if mode == "spin":
        deadline = time.perf_counter() + SPIN_S
        while time.perf_counter() < deadline:
            if select.select([sock], [], [], 0.0)[0]:
                return
    select.select([sock], [], [], 5.0)


def _recv_exactly(sock: socket.socket, n: int, mode: str) -> None:
    got = 0
    while got < n:
        _wait(sock, mode)
        chunk = sock.recv(65536)
        if not chunk:
            raise ConnectionError("peer closed")
        got += len(chunk)


def _echo(family: int, address, mode: str, nodelay: bool, ticks: int) -> None:
    """The autopilot's side: a bundle in, a reply out, ``ticks`` times."""
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.connect(address)
    if family == socket.AF_INET and nodelay:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    reply = bytes(REPLY)
    for _ in range(ticks):
        _recv_exactly(sock, sum(BUNDLE), mode)
        sock.sendall(reply)
    sock.close()


def measure(kind: str, mode: str, nodelay: bool = True, split: bool = False,
            ticks: int = 20000) -> dict:
    family = socket.AF_UNIX if kind == "unix" else socket.AF_INET
    with tempfile.TemporaryDirectory() as tmp:
        address = os.path.join(tmp, "link") if kind == "unix" else ("127.0.0.1", 0)
        server = socket.socket(family, socket.SOCK_STREAM)
        server.bind(address)
        server.listen(1)
        address = server.getsockname()
        peer = multiprocessing.get_context("fork").Process(
            target=_echo, args=(family, address, mode, nodelay, ticks))
        peer.start()
        conn, _ = server.accept()
        if family == socket.AF_INET and nodelay:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        parts = [bytes(n) for n in BUNDLE] if split else [bytes(sum(BUNDLE))]
        rtt = np.empty(ticks)
        for i in range(ticks):
            t0 = time.perf_counter()
            for part in parts:
                conn.sendall(part)
            _recv_exactly(conn, REPLY, mode)
            rtt[i] = time.perf_counter() - t0
        peer.join(10)
        conn.close()
        server.close()
    rtt_us = rtt[ticks // 10:] * 1e6                 # the first tenth is warm-up
    return {"link": kind, "wait": mode, "nodelay": nodelay, "writes_per_tick": len(parts),
            "rtt_us_median": float(np.median(rtt_us)),
            "rtt_us_p99": float(np.percentile(rtt_us, 99))}


CASES = (("tcp", "block", True, False), ("tcp", "poll", True, False),
         ("tcp", "spin", True, False), ("tcp", "spin", True, True),
         ("tcp", "spin", False, True), ("tcp", "block", False, True),
         ("unix", "block", True, False), ("unix", "spin", True, False))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = [measure(kind, mode, nodelay, split, args.ticks)
            for kind, mode, nodelay, split in CASES]
    if args.json:
        print(json.dumps({"ticks": args.ticks, "cases": rows}, indent=1))
        return 0
    for r in rows:
        print(f"{r['link']:<5} {r['wait']:<6} nodelay={str(r['nodelay']):<5} "
              f"writes={r['writes_per_tick']}  median {r['rtt_us_median']:7.1f} us  "
              f"p99 {r['rtt_us_p99']:8.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
