"""Helpers for the tests that run the real SITL, autopilot and launcher processes.

Every process is started in its own session with stdout and stderr going to files (no pipe can
fill up and block a child), and is registered with a ``Procs`` instance whose ``cleanup`` kills
what is still running. The launcher's children live in sessions of their own, so ``cleanup``
also kills, by pid, any process whose command line holds a marker the test chose (a unique
temporary path), which only processes started by that test can carry.
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 60.0          # generous: the runs take a few seconds on an idle 2-core machine


def child_env() -> dict:
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    env["MAVLINK20"] = "1"
    return env


def _default_signals() -> None:   # a child must see Ctrl-C even if the test runner ignores it
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Proc:
    """One started process and the files holding its output."""

    def __init__(self, popen: subprocess.Popen, out: Path, err: Path):
        self.popen, self.out, self.err = popen, out, err

    @property
    def pid(self) -> int:
        return self.popen.pid

    def stdout(self) -> str:
        return self.out.read_text(errors="replace") if self.out.exists() else ""

    def stderr(self) -> str:
        return self.err.read_text(errors="replace") if self.err.exists() else ""

    def wait(self, timeout: float = TIMEOUT_S) -> int:
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"pid {self.pid} ({' '.join(self.popen.args[2:])}) still "
                                 f"running after {timeout:g} s\n--- stdout\n{self.stdout()}"
                                 f"\n--- stderr\n{self.stderr()}") from None

    def wait_for(self, text: str, stream: str = "stderr", timeout: float = TIMEOUT_S) -> str:
        """Poll the process's output until ``text`` appears; the output so far."""
        read = self.stderr if stream == "stderr" else self.stdout
        deadline = time.monotonic() + timeout
        while True:
            got = read()
            if text in got:
                return got
            if self.popen.poll() is not None:
                got = read()         # it may have written the text just before exiting
                if text in got:
                    return got
                raise AssertionError(f"exited with {self.popen.returncode} before printing "
                                     f"{text!r}\n--- stdout\n{self.stdout()}\n--- stderr\n"
                                     f"{self.stderr()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"no {text!r} after {timeout:g} s\n--- stdout\n"
                                     f"{self.stdout()}\n--- stderr\n{self.stderr()}")
            time.sleep(0.02)

    def sitl_port(self, timeout: float = TIMEOUT_S) -> int:
        """The port from the SITL's first stdout line, ``SITL_PORT <n>``."""
        self.wait_for("\n", "stdout", timeout)
        first = self.stdout().splitlines()[0]
        assert first.startswith("SITL_PORT "), f"first stdout line is {first!r}"
        return int(first.split()[1])

    def sitl_done(self) -> dict:
        """The JSON of the SITL's final stdout line ``SITL_DONE {...}``."""
        lines = self.stdout().strip().splitlines()
        assert lines and lines[-1].startswith("SITL_DONE "), \
            f"last stdout line is not SITL_DONE:\n{self.stdout()}\n--- stderr\n{self.stderr()}"
        return json.loads(lines[-1][len("SITL_DONE "):])


class Procs:
    """The processes a test started; ``cleanup`` leaves none of them (nor their children)."""

    def __init__(self, workdir: Path):
        self.workdir = workdir
        self.started: list[Proc] = []
        self.markers: list[str] = []

    def start(self, module: str, *args: str, name: str | None = None) -> Proc:
        name = name or f"{module.replace('.', '_')}_{len(self.started)}"
        out, err = self.workdir / f"{name}.out", self.workdir / f"{name}.err"
        with open(out, "w") as fo, open(err, "w") as fe:
            popen = subprocess.Popen([sys.executable, "-m", module, *map(str, args)],
                                     cwd=ROOT, env=child_env(), stdin=subprocess.DEVNULL,
                                     stdout=fo, stderr=fe, start_new_session=True,
                                     preexec_fn=_default_signals)
        proc = Proc(popen, out, err)
        self.started.append(proc)
        return proc

    def mark(self, marker: str) -> str:
        """Also clean up any process whose command line contains ``marker``."""
        self.markers.append(marker)
        return marker

    def cleanup(self) -> None:
        for proc in self.started:
            if proc.popen.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            try:
                proc.popen.wait(10)
            except subprocess.TimeoutExpired:
                pass
        for marker in self.markers:
            for pid in pids_with(marker):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass


def _state(pid: int) -> str | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rpartition(")")[2].split()[0]


def pids_with(marker: str) -> list[int]:
    """Live (not zombie) processes whose command line contains ``marker``."""
    found = []
    me = os.getpid()
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == me:
            continue
        try:
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
        except OSError:
            continue
        if marker.encode() in cmdline and _state(int(entry)) not in (None, "Z", "X"):
            found.append(int(entry))
    return found


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie awaiting its parent counts as dead)."""
    return _state(pid) not in (None, "Z", "X")


def wait_gone(marker: str, timeout: float = 15.0) -> list[int]:
    """Wait until no process carries ``marker``; the pids still there after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        left = pids_with(marker)
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nobody holds right now (for a ground station's socket)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 nobody listens on right now (for a server a test starts)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
