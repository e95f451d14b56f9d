"""The contract between ``rov-sitl`` (the launcher) and the two processes it starts: they die
with it, however it dies, and leave nothing behind.

The launcher puts its pid in ``ROV_SITL_LAUNCHER_PID`` and, when it logs to a temporary folder
of its own, that folder in ``ROV_SITL_SCRATCH``. A child that finds them:

- asks Linux for SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``): a SIGTERM, not a
  SIGKILL, because the autopilot must still command zero thrust, close its bus and persist its
  parameters on the way out, and the SITL must close its sockets; both treat SIGTERM as Ctrl-C;
- checks its parent pid in its loop (``Lifeline.check``): the same on systems without prctl, and
  for a launcher that died before the prctl ran (then the child was already re-parented);
- when the launcher is gone, removes its own files from the scratch folder instead of
  assembling logs nobody will read, then the folder itself if it is empty: whichever child
  goes last removes it (``Lifeline.leave``).

A launcher killed with SIGKILL between creating its folder and starting the first child leaves
the folder: scratch folders carry the launcher's pid (``rov-sitl-<pid>-*``) and the next
launcher removes those of pids that no longer run (``sweep_scratch``).
"""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import signal
import time
import sys
import tempfile
from pathlib import Path

ENV_PARENT = "ROV_SITL_LAUNCHER_PID"
ENV_SCRATCH = "ROV_SITL_SCRATCH"
PREFIX = "rov-sitl-"
PR_SET_PDEATHSIG = 1


class LauncherGone(KeyboardInterrupt):
    """Raised in a child's loop when the launcher that started it no longer runs."""


def set_parent_death_signal(sig: int = signal.SIGTERM) -> bool:
    """Linux: deliver ``sig`` to this process when its parent dies. False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class Lifeline:
    """A child's tie to the launcher (inactive when the process was not started by one)."""

    check_period_s = 0.01      # wall s between two looks from ``check``

    def __init__(self, parent_pid: int | None = None, scratch: Path | None = None):
        self.parent_pid = parent_pid
        self.scratch = Path(scratch) if scratch else None
        self._next_check_s = -math.inf

    @classmethod
    def from_env(cls, environ=None) -> "Lifeline":
        env = os.environ if environ is None else environ
        pid = env.get(ENV_PARENT, "")
        return cls(int(pid) if pid.isdigit() else None, env.get(ENV_SCRATCH) or None)

    @property
    def active(self) -> bool:
        return self.parent_pid is not None

    def attach(self, sig: int = signal.SIGTERM) -> bool:
        """Ask for ``sig`` on the launcher's death; False if it is already gone."""
        if not self.active:
            return True
        set_parent_death_signal(sig)
        return not self.gone

    @property
    def gone(self) -> bool:
        return self.active and os.getppid() != self.parent_pid

    def gone_after_signal(self, grace_s: float = 0.3) -> bool:
        """``gone``, asked on the way out after a signal: the parent-death SIGTERM can arrive
        a moment before getppid() shows the new parent (seen: the children then kept their
        logs in a dead launcher's folder), so look again for up to ``grace_s``."""
        deadline = time.monotonic() + grace_s
        while self.active and not self.gone and time.monotonic() < deadline:
            time.sleep(0.005)
        return self.gone

    def check(self) -> None:
        """LauncherGone if the launcher has gone; looks at most every ``check_period_s`` (a
        loop calls it each tick, and getppid is a system call; the parent-death signal is the
        prompt notice)."""
        if not self.active:
            return
        now = time.monotonic()
        if now < self._next_check_s:
            return
        self._next_check_s = now + self.check_period_s
        if os.getppid() != self.parent_pid:
            raise LauncherGone

    def owns(self, folder: Path | None) -> bool:
        """True if ``folder`` is the launcher's scratch folder (its logs are not the user's)."""
        return (folder is not None and self.scratch is not None
                and Path(folder).resolve() == self.scratch.resolve())

    def leave(self, names=()) -> None:
        """The launcher is gone: remove ``names`` (this process's files) from the scratch
        folder, then the folder if nothing else is left in it."""
        if self.scratch is None:
            return
        for name in names:
            try:
                (self.scratch / name).unlink()
            except OSError:
                pass
        try:
            self.scratch.rmdir()
        except OSError:          # the other child's files are still there, or already gone
            pass


def attach_early() -> None:
    """First thing in a child started by the launcher, before its (slow) imports: the
    launcher's death delivers SIGTERM at once, and until ``run_child`` takes over a SIGTERM
    only removes the scratch folder if it is empty and exits (there is nothing else to clean
    yet); a launcher already gone ends this process here."""
    lifeline = Lifeline.from_env()
    if not lifeline.active:
        return
    signal.signal(signal.SIGTERM, _die_early)
    if not lifeline.attach():
        _die_early()


def _die_early(*_args) -> None:
    Lifeline.from_env().leave(())
    os._exit(128 + signal.SIGTERM)


def run_child(body, own_files, say) -> int:
    """A child's main: SIGTERM and SIGINT raise KeyboardInterrupt (whatever the parent left
    them as), the launcher's death delivers SIGTERM, then ``body(lifeline)``; its exit code, or
    130 if interrupted before it handled the signal itself. When the launcher is gone,
    ``own_files`` are removed from its scratch folder on the way out."""
    lifeline = Lifeline.from_env()
    signal.signal(signal.SIGTERM, _raise_interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if not lifeline.attach():          # the launcher died before this process got going
            raise LauncherGone
        return body(lifeline)
    except KeyboardInterrupt:
        say("interrupted")
        return 130
    finally:
        if lifeline.gone_after_signal():   # nobody reads the logs: leave no file behind
            lifeline.leave(own_files)


def _raise_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def ignore_interrupts() -> None:
    """SIGTERM and SIGINT ignored: a second signal must not cut a cleanup short."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def write_line(stream, text: str) -> None:
    """``text`` and a newline on ``stream``, flushed; if the reader is gone (a broken pipe to a
    dead launcher) the stream is pointed at /dev/null instead of raising."""
    try:
        stream.write(text + "\n")
        stream.flush()
    except OSError:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, stream.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass


def child_env(scratch: Path | None, environ=None) -> dict:
    """The environment for the launcher's children: this process's pid, its scratch folder."""
    env = dict(os.environ if environ is None else environ)
    env[ENV_PARENT] = str(os.getpid())
    env.pop(ENV_SCRATCH, None)
    if scratch is not None:
        env[ENV_SCRATCH] = str(scratch)
    return env


def make_scratch() -> Path:
    """A temporary folder for a launcher's logs, named after its pid."""
    return Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-"))


def _pid_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:        # someone else's process: it runs
        return True
    return True


def sweep_scratch(tmpdir: str | None = None) -> list[Path]:
    """Remove the scratch folders of launchers that no longer run; the folders removed."""
    removed = []
    for path in Path(tmpdir or tempfile.gettempdir()).glob(f"{PREFIX}*-*"):
        pid = path.name[len(PREFIX):].partition("-")[0]
        if not pid.isdigit() or int(pid) == os.getpid() or _pid_runs(int(pid)):
            continue
        if path.is_dir() and not path.is_symlink() and path.stat().st_uid == os.getuid():
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed
