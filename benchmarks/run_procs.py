"""What the soak and the kill campaign share: starting ``rov-sitl`` with a private TMPDIR,
finding the processes of its run, reading their memory from /proc (Linux)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from autopilot.protocol.lifeline import ENV_PARENT

ROOT = Path(__file__).resolve().parents[1]
ROLES = {"sitl.main": "sitl", "autopilot.main": "autopilot"}


def start_launcher(args: list[str], tmpdir: Path, out_dir: Path, name: str) -> subprocess.Popen:
    """``python -m sitl.launcher ARGS`` with TMPDIR=tmpdir (so any file it leaves in a
    temporary folder is found there), output to files in ``out_dir``."""
    env = dict(os.environ, TMPDIR=str(tmpdir), PYTHONUNBUFFERED="1")
    with open(out_dir / f"{name}.out", "w") as out, open(out_dir / f"{name}.err", "w") as err:
        return subprocess.Popen([sys.executable, "-m", "sitl.launcher", *args], cwd=ROOT,
                                env=env, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                start_new_session=True)


def _read(path: str) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError:
        return b""


def state(pid: int) -> str | None:
    stat = _read(f"/proc/{pid}/stat").decode(errors="replace")
    return stat.rpartition(")")[2].split()[0] if stat else None


def alive(pid: int) -> bool:
    return state(pid) not in (None, "Z", "X")


def run_pids(launcher_pid: int) -> dict[int, str]:
    """The live processes of a launcher's run: itself and every process whose environment
    names it as the launcher (its children, also once re-parented), by role."""
    marker = f"{ENV_PARENT}={launcher_pid}".encode()
    found = {launcher_pid: "launcher"} if alive(launcher_pid) else {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == launcher_pid:
            continue
        if marker in _read(f"/proc/{entry}/environ").split(b"\0") and alive(int(entry)):
            cmd = _read(f"/proc/{entry}/cmdline").split(b"\0")
            role = next((r for m, r in ROLES.items() if m.encode() in cmd), "other")
            found[int(entry)] = role
    return found


def rss_mb(pid: int, field: str = "VmRSS") -> float | None:
    for line in _read(f"/proc/{pid}/status").decode(errors="replace").splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024.0
    return None


def wait_gone(pids, timeout_s: float) -> tuple[list[int], float]:
    """Poll until none of ``pids`` runs or ``timeout_s``: (those left, seconds waited)."""
    t0 = time.monotonic()
    while True:
        left = [p for p in pids if alive(p)]
        waited = time.monotonic() - t0
        if not left or waited >= timeout_s:
            return left, waited
        time.sleep(0.02)


def stop(proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    """SIGTERM to a launcher (it stops its children and cleans up), SIGKILL if it hangs."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
    proc.wait()


def interrupt_on_sigterm() -> None:
    """SIGTERM as Ctrl-C, so that a benchmark's ``finally`` stops what it started."""
    def _raise(*_args):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _raise)


def private_tmpdir(prefix: str) -> Path:
    return Path(tempfile.mkdtemp(prefix=prefix))
