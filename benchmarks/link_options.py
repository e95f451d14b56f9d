"""The lockstep link's OS options, measured (issue 14 item 4): a two-process ping-pong of one
tick's bytes (the SITL's sensor bundle out, the autopilot's HIL_ACTUATOR_CONTROLS back) over

- TCP on 127.0.0.1 with TCP_NODELAY, the waiting side blocking in select (the vehicle's way),
  busy-polling, or spinning 200 us then blocking (what ``--speedup max`` does today);
- TCP without TCP_NODELAY, the bundle as one write or as one write per message (Nagle);
- a Unix-domain stream socket, blocking or spinning;

and the serial thruster board's two transports (sitl/thruster_board.py, ``--serial-link``): a
pty pair against a Unix-domain socket pair, a six-thruster COMMAND out and a STATUS back
(``serial``: a pty hands each write to the kernel's tty worker thread before the reader sees it).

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
import tty

import numpy as np

BUNDLE = (120, 52, 40, 33)          # HIL_SENSOR, HIL_STATE_QUATERNION, ... (bytes, measured)
REPLY = 81                          # HIL_ACTUATOR_CONTROLS
SPIN_S = 200e-6
SERIAL_COMMAND = 20                 # a six-thruster COMMAND frame (docs/serial_protocol.md)
SERIAL_STATUS = 56                  # a six-thruster STATUS frame


def _wait(fd: int, mode: str) -> None:
    if mode == "poll":
        while not select.select([fd], [], [], 0.0)[0]:
            pass
        return
    if mode == "spin":
        deadline = time.perf_counter() + SPIN_S
        while time.perf_counter() < deadline:
            if select.select([fd], [], [], 0.0)[0]:
                return
    select.select([fd], [], [], 5.0)


def _read_exactly(fd: int, n: int, mode: str, timeout_s: float = 10.0) -> None:
    """Wait (``mode``) and read until ``n`` bytes have come on ``fd`` (a socket's or a pty's)."""
    got = 0
    deadline = time.monotonic() + timeout_s
    while got < n:
        _wait(fd, mode)
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{n - got} of {n} bytes not come in {timeout_s:g} s")
            continue
        if not chunk:
            raise ConnectionError("peer closed")
        got += len(chunk)


def _answer(fd: int, request: int, reply: bytes, mode: str, ticks: int) -> None:
    """The far side: ``request`` bytes in, ``reply`` out, ``ticks`` times."""
    for _ in range(ticks):
        _read_exactly(fd, request, mode)
        os.write(fd, reply)


def _round_trips(fd: int, parts: list[bytes], answer: int, mode: str, ticks: int) -> np.ndarray:
    """Seconds from the first write of ``parts`` to the whole ``answer``, each tick."""
    rtt = np.empty(ticks)
    for i in range(ticks):
        t0 = time.perf_counter()
        for part in parts:
            os.write(fd, part)
        _read_exactly(fd, answer, mode)
        rtt[i] = time.perf_counter() - t0
    return rtt


def _row(link: str, mode: str, nodelay: bool | None, writes: int, rtt: np.ndarray) -> dict:
    rtt_us = rtt[len(rtt) // 10:] * 1e6              # the first tenth is warm-up
    return {"link": link, "wait": mode, "nodelay": nodelay, "writes_per_tick": writes,
            "rtt_us_median": float(np.median(rtt_us)),
            "rtt_us_p99": float(np.percentile(rtt_us, 99))}


def _echo(family: int, address, mode: str, nodelay: bool, ticks: int) -> None:
    """The autopilot's side: a bundle in, a reply out, ``ticks`` times."""
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.connect(address)
    if family == socket.AF_INET and nodelay:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    _answer(sock.fileno(), sum(BUNDLE), bytes(REPLY), mode, ticks)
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
        rtt = _round_trips(conn.fileno(), parts, REPLY, mode, ticks)
        peer.join(10)
        conn.close()
        server.close()
    return _row(kind, mode, nodelay, len(parts), rtt)


def _serial_pair(kind: str) -> tuple[int, int]:
    """(the autopilot's end, the board's end), non-blocking file descriptors."""
    if kind == "pty":
        master, slave = os.openpty()
        tty.setraw(slave)                 # as sitl/thruster_board.py opens it
        ends = (slave, master)
    else:
        a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        ends = (a.detach(), b.detach())
    for fd in ends:
        os.set_blocking(fd, False)
    return ends


def measure_serial(kind: str, mode: str, ticks: int = 20000) -> dict:
    """The thruster board's link: a COMMAND out, its STATUS back, each tick."""
    ours, board = _serial_pair(kind)
    peer = multiprocessing.get_context("fork").Process(
        target=_answer, args=(board, SERIAL_COMMAND, bytes(SERIAL_STATUS), mode, ticks))
    peer.start()
    try:
        rtt = _round_trips(ours, [bytes(SERIAL_COMMAND)], SERIAL_STATUS, mode, ticks)
        peer.join(10)
    finally:
        os.close(ours)
        os.close(board)
    return _row(f"serial-{kind}", mode, None, 1, rtt)


SERIAL_CASES = (("pty", "spin"), ("unix", "spin"), ("pty", "block"), ("unix", "block"))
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
    rows += [measure_serial(kind, mode, args.ticks) for kind, mode in SERIAL_CASES]
    if args.json:
        print(json.dumps({"ticks": args.ticks, "cases": rows}, indent=1))
        return 0
    for r in rows:
        print(f"{r['link']:<12} {r['wait']:<6} nodelay={str(r['nodelay']):<5} "
              f"writes={r['writes_per_tick']}  median {r['rtt_us_median']:7.1f} us  "
              f"p99 {r['rtt_us_p99']:8.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
