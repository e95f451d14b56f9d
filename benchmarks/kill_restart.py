"""kill -9 of the autopilot at random times (issue 11, item 4), against a real SITL:

    python -m benchmarks.kill_restart [--trials 20] [--seed 1] [--json]

One ``rov-sitl-sim`` (the default scenario, real time, waiting for ever) and an autopilot with a
``--state`` folder. Each trial starts the autopilot, connects a pymavlink ground station, and
either uploads a mission (10-80 items), kill -9ing the autopilot once a random number of its
items have gone out (0 to all: before, mid upload, before the ACK) or after the ACK, or sets
parameters one by one, each PARAM_SET waiting for its PARAM_VALUE, with a timer, started at the
first PARAM_VALUE (so that every parameter trial has something acknowledged to lose, however
slow the machine), that kill -9s the autopilot at a random time in 0.05-1.5 s (mid parameter
save). The autopilot is started
again on the same ``--state`` and checked: it is disarmed, holds the last mission whose
MISSION_ACK was ACCEPTED (or the one whose upload was cut after its save, never a mix), and
every parameter holds the value of its last PARAM_VALUE (or of the PARAM_SET then in flight).
Figures printed, nothing asserted here (tests/test_kill_restart.py runs a short form and
asserts). The processes started here are stopped on the way out."""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from gcs_scripts import mission_client as mc
from gcs_scripts import mission_transfer
from gcs_scripts.mission_files import MissionItem, home_item

HOME = (36.07, 120.38)                       # config/scenarios/default.yaml
PARAMS = {"WP_RADIUS_M": (0.5, 5.0), "OSMC_THETA": (0.1, 0.5), "OSMC_SIGMA": (0.1, 0.5),
          "OSMC_GAMMA_X": (20.0, 80.0)}


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _start(module: str, *args, log: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", module, *map(str, args)], env=env,
                            stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _sitl_port(log: Path, proc, timeout_s: float = 60.0) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        for line in log.read_text().splitlines():
            if line.startswith("SITL_PORT "):
                return int(line.split()[1])
        time.sleep(0.05)
    raise RuntimeError(f"no SITL_PORT from the simulator:\n{log.read_text()}")


def mission(rng: random.Random) -> list[MissionItem]:
    n = rng.randint(10, 80)
    items = [home_item(*HOME)]
    for seq in range(1, n):
        items.append(MissionItem(seq, 0, 3, 16, 0.0, 0.5, 0.0, 0.0,
                                 round(HOME[0] + 1e-5 * seq, 7),
                                 round(HOME[1] + 1e-5 * (seq % 3), 7), -2.0 - seq % 5, 1))
    return items


class Campaign:
    def __init__(self, workdir: Path, seed: int):
        self.dir, self.rng = workdir, random.Random(seed)
        self.state = workdir / "state"
        self.sim = _start("sitl.main", "--scenario", "default", "--port", 0, "--give-up", 0,
                          log=workdir / "sitl.log")
        self.port = _sitl_port(workdir / "sitl.log", self.sim)
        self.gcs_port = 14600 + self.rng.randint(0, 2000)
        self.ap = None
        self.conn = None
        self.acked: dict[str, float] = {}        # last PARAM_VALUE per name
        self.in_flight: dict[str, float] = {}    # a PARAM_SET sent, not yet answered
        self.mission: list | None = None         # last ACCEPTED upload (None: none yet)
        self.uploading: list | None = None
        self.starts = 0
        self.done = 0                            # this trial: PARAM_VALUEs / ACCEPTED uploads

    def start_autopilot(self) -> None:
        self.starts += 1
        self.ap = _start("autopilot.main", "--scenario", "default", "--sitl",
                         f"127.0.0.1:{self.port}", "--state", self.state, "--gcs-peer",
                         f"127.0.0.1:{self.gcs_port}", log=self.dir / f"ap{self.starts}.log")
        if self.conn is None:
            self.conn = mc.connect(f"udpin:127.0.0.1:{self.gcs_port}", timeout=60.0)
        elif mc.receive(self.conn, ("HEARTBEAT",), 60.0) is None:
            raise RuntimeError("the restarted autopilot sends no HEARTBEAT")

    def kill_later(self, after_s: float) -> threading.Timer:
        pid = self.ap.pid
        timer = threading.Timer(after_s, lambda: os.kill(pid, signal.SIGKILL))
        timer.start()
        return timer

    # ------------------------------------------------------------------ the work cut short
    def upload(self) -> str:
        """Upload a mission, the autopilot killed once ``k`` items (random) have gone out:
        before its first item, mid upload, after the last one; or (one time in two) once the
        upload is acknowledged, so that the next trials check an ACCEPTED mission is kept."""
        items = mission(self.rng)
        k = self.rng.choice([len(items) + 1, self.rng.randint(0, len(items))])
        pid = self.ap.pid

        def progress(sent: int, _total: int) -> None:
            if sent >= k and self.ap.poll() is None:
                os.kill(pid, signal.SIGKILL)

        self.uploading = items
        if k == 0:
            progress(0, len(items))
        try:
            result = mission_transfer.upload(self.conn, items, progress, 0.3, 2)
            if result == "MAV_MISSION_ACCEPTED":
                self.mission, self.uploading = items, None
                self.done += 1
        except mc.MavlinkError:
            pass
        if self.ap.poll() is None:
            os.kill(pid, signal.SIGKILL)
        return (f"after item {k} of {len(items)}" if k <= len(items) else
                f"after the ACK of {len(items)} items")

    def set_params(self, kill_after_s: float) -> threading.Timer | None:
        """PARAM_SETs one by one until one goes unanswered; the kill timer starts at the first
        answer (the first set may wait 10 s for it: a loaded machine)."""
        timer = None
        for _ in range(400):                            # more than fit before the kill
            name = self.rng.choice(sorted(PARAMS))
            value = f32(round(self.rng.uniform(*PARAMS[name]), 3))
            self.in_flight = {name: value}
            self.conn.mav.param_set_send(self.conn.target_system, self.conn.target_component,
                                         name.encode(), value, 9)
            deadline = time.monotonic() + (0.5 if timer else 10.0)
            while time.monotonic() < deadline:
                m = mc.receive(self.conn, ("PARAM_VALUE",), 0.1)
                if m is not None and m.param_id == name:
                    self.acked[name] = f32(m.param_value)
                    self.in_flight = {}
                    self.done += 1
                    timer = timer or self.kill_later(kill_after_s)
                    break
            else:
                return timer                            # killed: no answer
        return timer

    # ------------------------------------------------------------------ the check
    def check(self) -> list[str]:
        problems = []
        held = [(it.x, it.y, it.z) for it in mission_transfer.download(self.conn, None,
                                                                      1.0, 3)][1:]
        kept = [[(it.x, it.y, it.z) for it in m][1:]
                for m in (self.mission, self.uploading) if m is not None]
        if held not in kept + ([[]] if self.mission is None else []):
            problems.append(f"mission: {len(held)} items after home, expected "
                            f"{' or '.join(str(len(k)) for k in kept) or 0}")
        elif self.uploading is not None and held == kept[-1]:
            self.mission = self.uploading             # saved before the kill: now the mission
        self.uploading = None
        for name, value in self.acked.items():
            now = self.read_param(name)
            if now not in {value, self.in_flight.get(name, value)}:
                problems.append(f"{name} = {now}, acknowledged {value}")
        if self.in_flight:
            self.acked.update({n: v for n, v in self.in_flight.items()
                               if self.read_param(n) == v})
        self.in_flight = {}
        if mc.vehicle_state(self.conn)[0]:
            problems.append("restarted armed")
        return problems

    def read_param(self, name: str) -> float | None:
        for _ in range(3):
            self.conn.mav.param_request_read_send(self.conn.target_system,
                                                  self.conn.target_component, name.encode(), -1)
            m = mc.receive(self.conn, ("PARAM_VALUE",), 1.0)
            while m is not None and m.param_id != name:
                m = mc.receive(self.conn, ("PARAM_VALUE",), 1.0)
            if m is not None:
                return f32(m.param_value)
        return None

    def trial(self, kind: str) -> dict:
        self.done = 0
        if kind == "upload":
            when = self.upload()
        else:
            after = self.rng.uniform(0.05, 1.5)
            timer = self.set_params(after)
            if timer is None:                           # never answered: kill it now
                timer = self.kill_later(0.0)
            timer.join()
            when = f"{after:.3f} s after the first PARAM_VALUE"
        cut = self.uploading is not None or bool(self.in_flight)
        self.ap.wait(10)
        self.start_autopilot()
        problems = self.check()
        return {"kind": kind, "killed": when, "acknowledged": self.done,
                "cut_mid_transfer": cut, "problems": problems}

    def close(self) -> None:
        for proc in (self.ap, self.sim):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait(5)
        if self.conn is not None:
            self.conn.close()


def campaign(trials: int, seed: int = 1, workdir: Path | None = None) -> dict:
    workdir = Path(workdir or tempfile.mkdtemp(prefix="kill-restart-"))
    run = Campaign(workdir, seed)
    try:
        run.start_autopilot()
        results = [run.trial("upload" if i % 2 == 0 else "params") for i in range(trials)]
    finally:
        run.close()
    lost = [r for r in results if r["problems"]]
    return {"trials": trials, "uploads": sum(r["kind"] == "upload" for r in results),
            "param_trials": sum(r["kind"] == "params" for r in results),
            "params_acknowledged": len(run.acked), "trials_with_loss": len(lost),
            "cut_mid_upload": sum(r["cut_mid_transfer"] for r in results
                                  if r["kind"] == "upload"),
            "cut_mid_param_set": sum(r["cut_mid_transfer"] for r in results
                                     if r["kind"] == "params"),
            "results": results, "workdir": str(workdir)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    out = campaign(args.trials, args.seed)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for r in out["results"]:
            print(f"{r['kind']:7s} killed {r['killed']} "
                  f"({r['acknowledged']} acknowledged, cut: {r['cut_mid_transfer']}): "
                  f"{'; '.join(r['problems']) or 'nothing lost'}")
        print(f"{out['trials_with_loss']} of {out['trials']} trials lost something")
    return 0


if __name__ == "__main__":
    sys.exit(main())
