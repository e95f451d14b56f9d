"""The Pi on the bench: ``rov-autopilot --vehicle-config FILE`` as a real process, with its
sensor board and thruster board on real ptys and its ground station on loopback UDP.

The test plays every peer the autopilot has on the vehicle, nothing mocked:
- the sensor board: the master of a pty whose slave is ``sensor_board.device``; it writes
  MAVLink 2 HIL_SENSOR (an IMU at rest, the pressure of ~1 m of water) at 200 Hz of *sensor
  time*, the test's own counter, paced loosely by the wall clock (the autopilot's clock is the
  sensor time, so the pacing does not matter);
- the thruster board: a :class:`sitl.thruster_board.SimThrusterBoard` on the master of a second
  pty, the slave being the serial output's ``device``; it runs on the wall clock here, so that
  its 250 ms watchdog means what it means on the vehicle;
- the ground station: a UDP socket on 127.0.0.1, the config's only peer.

Only loopback addresses are ever used.
"""
from __future__ import annotations

import errno
import os
import signal
import socket
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from autopilot.protocol.mavlink_dialect import mavlink  # noqa: E402

from autopilot.messages import ImuSample  # noqa: E402
from autopilot.model import load_frame  # noqa: E402
from autopilot.protocol.sitl_link import SITL_COMPID, SITL_SYSID, SensorEncoder  # noqa: E402
from autopilot.hydrostatics import pressure_from_depth  # noqa: E402
from sitl.thruster_board import SimThrusterBoard, close_pty, open_pty  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PI = ROOT / "config" / "pi"
N_THRUSTERS = len(load_frame("vectored6").thrusters)
TICK_S = 0.005                 # 200 Hz of sensor time
BATCH = 10                     # HIL_SENSOR written per pump step
STEP_S = 0.05                  # wall time between pump steps (10 ticks / 50 ms: real time)
DEPTH_M = 1.0
LOST = "sensor link lost: zero thrust, reconnecting"   # Runtime.run
ARMED_BIT = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
DEADLINE_S = 5.0               # generous upper bound for anything that should take < 1 s


# ----------------------------------------------------------------------------- the peers

class SensorBoard:
    """The sensor board on a pty master: HIL_SENSOR at rest, ~1 m deep."""

    def __init__(self):
        self.fd, self.device = open_pty()     # the slave stays open here: no EIO before the
        self.mav = mavlink.MAVLink(None, SITL_SYSID, SITL_COMPID)     # autopilot opens it
        home = yaml.safe_load((PI / "autopilot.yaml").read_text())["home"]
        self.enc = SensorEncoder(self.mav, home["lat_deg"], home["lon_deg"])
        self.ticks = 0                        # HIL_SENSOR sent: the sensor time's counter
        self.plugged = True

    def feed(self, n: int) -> None:
        chunks = []
        for _ in range(n):
            self.ticks += 1
            imu = ImuSample(self.ticks * TICK_S, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
            chunks.append(self.enc.hil_sensor(imu, pressure_from_depth(DEPTH_M), DEPTH_M, 15.0))
        data = b"".join(chunks)
        while data:                           # non-blocking master: the autopilot drains it
            try:
                data = data[os.write(self.fd, data):]
            except BlockingIOError:
                time.sleep(0.002)

    def written_back(self) -> bytes:
        """Whatever the autopilot wrote to the sensor board (expected: nothing)."""
        if not self.plugged:
            return b""
        try:
            return os.read(self.fd, 4096)
        except OSError as exc:
            assert exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK), exc
            return b""

    def unplug(self) -> None:
        self.plugged = False
        close_pty(self.fd)


class RecordingBoard:
    """The thruster board, keeping every COMMAND it applied: (seq, commands, armed)."""

    def __init__(self):
        fd, self.device = open_pty()
        self.board = SimThrusterBoard(fd, N_THRUSTERS)
        self.board.on_applied = self._record
        self.frames: list[tuple[int, tuple, bool]] = []

    def _record(self, frame) -> None:
        self.frames.append((frame.seq, tuple(frame.commands), frame.armed))

    def __getattr__(self, name):            # the board's own state and methods
        return getattr(self.board, name)

    def serve(self) -> None:
        """One pass of the board's firmware loop, on the wall clock."""
        now = time.monotonic()
        self.service(now)
        self.publish_status(now, [0.0] * self.n, [0.0] * self.n, 16.0)
        self.commands(now)                    # runs the watchdog


class GroundStation:
    """A UDP socket on loopback: the config's peer. Collects what the autopilot sends."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, 255, 190)
        self.mav.robust_parsing = True
        self.autopilot: tuple[str, int] | None = None   # where the datagrams come from
        self.msgs: list = []

    def drain(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                return
            assert addr[0] == "127.0.0.1", addr
            self.autopilot = addr
            self.msgs += [m for m in self.mav.parse_buffer(data) or []
                          if m.get_type() != "BAD_DATA"]

    def of(self, kind: str) -> list:
        return [m for m in self.msgs if m.get_type() == kind]

    def send(self, msg) -> None:
        assert self.autopilot is not None and self.autopilot[0] == "127.0.0.1"
        self.sock.sendto(msg.pack(self.mav), self.autopilot)

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def bench():
    sensor, board, gcs = SensorBoard(), RecordingBoard(), GroundStation()
    yield sensor, board, gcs
    if sensor.plugged:
        sensor.unplug()
    board.close()
    gcs.close()


def write_config(tmp_path: Path, sensor_device: str, output, gcs_port: int) -> Path:
    """config/pi/autopilot.yaml with the bench's devices, loopback GCS and temp folders."""
    cfg = yaml.safe_load((PI / "autopilot.yaml").read_text())
    cfg["sensor_board"]["device"] = sensor_device
    cfg["output"] = output
    cfg["gcs"] = {"bind": "127.0.0.1:0", "peers": [f"127.0.0.1:{gcs_port}"]}
    cfg["state_dir"] = str(tmp_path / "state")
    cfg["log_dir"] = str(tmp_path / "logs")
    path = tmp_path / "autopilot.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def serial_output(tmp_path: Path, device: str) -> str:
    """A serial.yaml like config/pi/serial.yaml on ``device``; the name autopilot.yaml gives."""
    out = yaml.safe_load((PI / "serial.yaml").read_text())
    out["device"] = device
    (tmp_path / "serial.yaml").write_text(yaml.safe_dump(out))
    return "serial.yaml"


# ----------------------------------------------------------------------------- the run

class Bench:
    """The pump: feed the sensor board, serve the thruster board, listen to the GCS."""

    def __init__(self, proc, sensor: SensorBoard, board: RecordingBoard, gcs: GroundStation):
        self.proc, self.sensor, self.board, self.gcs = proc, sensor, board, gcs
        self.echoed = b""

    def step(self, feed: bool) -> None:
        if feed:
            self.sensor.feed(BATCH)
        deadline = time.monotonic() + STEP_S
        while True:
            self.board.serve()
            self.gcs.drain()
            self.echoed += self.sensor.written_back()
            left = deadline - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(0.01, left))

    def until(self, what: str, done, feed: bool = True, timeout: float = DEADLINE_S) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            assert self.proc.popen.poll() is None, \
                f"the autopilot exited ({self.proc.popen.returncode}) waiting for {what}\n" \
                f"{self.proc.stderr()}"
            assert time.monotonic() < deadline, \
                f"still waiting for {what} after {timeout:g} s: {self.sensor.ticks} ticks fed, " \
                f"{len(self.board.frames)} COMMANDs\n--- stderr\n{self.proc.stderr()}"
            self.step(feed)

    def for_wall(self, seconds: float, feed: bool) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.step(feed)

    def caught_up(self) -> bool:
        """One COMMAND per HIL_SENSOR fed so far."""
        return len(self.board.frames) >= self.sensor.ticks


def _assert_disarmed_zeros(frames, where: str) -> None:
    assert frames, f"no COMMAND {where}"
    bad = [f for f in frames if f[2] or any(c != 0.0 for c in f[1])]
    assert not bad, f"{len(bad)} COMMANDs {where} not all-zero and disarmed, e.g. {bad[0]}"
    assert all(len(f[1]) == N_THRUSTERS for f in frames)


def start_autopilot(tmp_path, procs, bench):
    """``rov-autopilot --vehicle-config`` on the bench's ptys and GCS port, ready and disarmed."""
    sensor, board, gcs = bench
    config = write_config(tmp_path, sensor.device, serial_output(tmp_path, board.device),
                          gcs.port)
    ap = procs.start("autopilot.main", "--vehicle-config", config, name="autopilot")
    ap.wait_for("disarmed, waiting for a ground station", timeout=15.0)
    return ap, Bench(ap, sensor, board, gcs)


def test_the_pi_on_the_bench(tmp_path, procs, bench):
    sensor, board, gcs = bench
    ap, run = start_autopilot(tmp_path, procs, bench)

    # (1) telemetry to the configured peer: a submarine, disarmed
    run.until("HEARTBEAT", lambda: gcs.of("HEARTBEAT"))
    hb = gcs.of("HEARTBEAT")[-1]
    assert hb.type == mavlink.MAV_TYPE_SUBMARINE == 12
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert not hb.base_mode & ARMED_BIT, f"armed at boot: base_mode {hb.base_mode:#x}"
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1

    # (2) one COMMAND per HIL_SENSOR, zeros and the armed flag clear
    run.until("a COMMAND per HIL_SENSOR", run.caught_up)
    before = (sensor.ticks, len(board.frames))
    run.until("a second HEARTBEAT (1 Hz of sensor time)", lambda: len(gcs.of("HEARTBEAT")) >= 2)
    run.until("a COMMAND per HIL_SENSOR", run.caught_up)
    fed, commanded = sensor.ticks - before[0], len(board.frames) - before[1]
    assert fed >= 5 * BATCH and commanded == fed, (fed, commanded)
    assert len(board.frames) == sensor.ticks, "a COMMAND per HIL_SENSOR from the first"
    seqs = [f[0] for f in board.frames]
    assert all((b - a) & 0xFF == 1 for a, b in zip(seqs, seqs[1:])), "COMMAND seq gaps"
    _assert_disarmed_zeros(board.frames, "while disarmed")
    assert board.nacks_sent == 0
    assert all(not m.base_mode & ARMED_BIT for m in gcs.of("HEARTBEAT"))

    # (3) nothing goes back to the sensor board (send_actuators writes nothing)
    assert run.echoed == b"", f"the autopilot wrote {len(run.echoed)} bytes to the sensor board"

    # (4) no HIL_SENSOR, no COMMAND: the board's watchdog trips
    # (the board runs on the wall clock: a loaded machine may have tripped it before, too)
    pause_at = len(board.frames)
    run.for_wall(0.5, feed=False)
    assert len(board.frames) == pause_at, "COMMANDs without a HIL_SENSOR"
    assert board.watchdog_tripped and board.watchdog_trips >= 1
    run.until("the COMMANDs again, clearing the watchdog",
              lambda: len(board.frames) > pause_at and not board.watchdog_tripped)
    run.until("a COMMAND per HIL_SENSOR", run.caught_up)
    assert len(board.frames) == sensor.ticks
    _assert_disarmed_zeros(board.frames, "after the pause")

    # (5) the sensor board is unplugged: logged, zero thrust, still serving the GCS
    assert run.echoed == b""
    unplugged_at = len(board.frames)
    sensor.unplug()
    ap.wait_for(LOST, timeout=DEADLINE_S)
    run.until("the zero COMMAND of the loss", lambda: len(board.frames) > unplugged_at,
              feed=False)
    _assert_disarmed_zeros(board.frames[unplugged_at:], "after the loss")
    assert ap.popen.poll() is None, ap.stderr()
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"CTRL_TYPE", -1))
    run.until("PARAM_VALUE with the sensor board gone",
              lambda: any(m.param_id == "CTRL_TYPE" for m in gcs.of("PARAM_VALUE")), feed=False)
    assert [m.param_value for m in gcs.of("PARAM_VALUE")
            if m.param_id == "CTRL_TYPE"][-1] == 2.0                  # OSMC
    assert ap.popen.poll() is None and ap.stderr().count(LOST) == 1
    assert "Traceback" not in ap.stderr()

    # (6) SIGINT: exit 0, the board's last COMMAND all zeros and disarmed
    os.kill(ap.pid, signal.SIGINT)
    assert ap.wait(10.0) == 0, ap.stderr()
    board.serve()
    assert board.frames[-1][2] is False and all(c == 0.0 for c in board.frames[-1][1])
    assert board.commands(time.monotonic()) == [0.0] * N_THRUSTERS
    err = ap.stderr()
    assert "stopped after" in err and "Traceback" not in err, err
    logs = tmp_path / "logs"
    data = np.load(logs / "autopilot.npz")["data"]
    assert len(data) == sensor.ticks                    # one row per HIL_SENSOR
    assert data[-1, 0] == pytest.approx(sensor.ticks * TICK_S)
    assert (logs / "gcs.tlog").stat().st_size > 0


def test_heartbeat_goes_on_while_the_sensor_board_is_unplugged(tmp_path, procs, bench):
    sensor, board, gcs = bench
    ap, run = start_autopilot(tmp_path, procs, bench)
    run.until("HEARTBEAT", lambda: gcs.of("HEARTBEAT"))
    sensor.unplug()
    ap.wait_for(LOST, timeout=DEADLINE_S)
    run.step(feed=False)
    seen = len(gcs.of("HEARTBEAT"))
    run.until("a HEARTBEAT with the sensor board gone", lambda: len(gcs.of("HEARTBEAT")) > seen,
              feed=False, timeout=2.5)                   # HEARTBEAT is 1 Hz
    assert ap.popen.poll() is None



def test_sensor_silence_while_armed_disarms_and_stays_disarmed(tmp_path, procs, bench):
    """The sensor-loss failsafe: a sensor board that stops sending while armed is reported
    (STATUSTEXT CRITICAL, HEARTBEAT disarmed and CRITICAL) and, once it sends again, the vehicle
    stays disarmed until the pilot arms."""
    sensor, board, gcs = bench
    ap, run = start_autopilot(tmp_path, procs, bench)
    run.until("HEARTBEAT", lambda: gcs.of("HEARTBEAT"))
    beat = lambda: gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))   # noqa: E731
    beat()
    gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    run.until("armed", lambda: gcs.of("HEARTBEAT")[-1].base_mode & ARMED_BIT)
    silent_at = time.monotonic()
    lost = lambda: [m for m in gcs.of("STATUSTEXT")  # noqa: E731
                    if m.text.startswith("Sensor data lost")]
    run.until("the sensor-loss STATUSTEXT", lost, feed=False, timeout=DEADLINE_S)
    reported_s = time.monotonic() - silent_at
    assert lost()[0].text == "Sensor data lost: disarmed" and lost()[0].severity == 2
    assert reported_s < 1.0 + 0.5, reported_s            # SENSOR_SILENT_S, plus a loop pass
    seen = len(gcs.of("HEARTBEAT"))
    run.until("a HEARTBEAT while silent", lambda: len(gcs.of("HEARTBEAT")) > seen, feed=False,
              timeout=2.5)
    hb = gcs.of("HEARTBEAT")[-1]
    assert not hb.base_mode & ARMED_BIT and hb.system_status == mavlink.MAV_STATE_CRITICAL
    beat()
    resumed_at = len(board.frames)
    run.until("the sensor-back STATUSTEXT", lambda: any(
        m.text.startswith("Sensor data back") for m in gcs.of("STATUSTEXT")))
    run.for_wall(1.5, feed=True)
    _assert_disarmed_zeros(board.frames[resumed_at:], "after sensing returned")
    assert not gcs.of("HEARTBEAT")[-1].base_mode & ARMED_BIT
    assert "Traceback" not in ap.stderr()



def test_pilot_input_lost_after_fs_pilot_timeout(tmp_path, procs, bench):
    """FS_PILOT_INPUT 1 (warn only; ArduSub's default 2 disarms), FS_PILOT_TIMEOUT 3 s:
    MANUAL_CONTROL stops while armed ->
    "Lost manual control" (CRITICAL) 3 s of sensor time later, HEARTBEAT CRITICAL, still armed;
    new sticks clear it."""
    sensor, board, gcs = bench
    ap, run = start_autopilot(tmp_path, procs, bench)
    run.until("HEARTBEAT", lambda: gcs.of("HEARTBEAT"))
    beat = lambda: gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))   # noqa: E731
    sticks = lambda: gcs.send(gcs.mav.manual_control_encode(1, 0, 0, 500, 0, 0))  # noqa: E731
    beat()
    gcs.send(gcs.mav.param_set_encode(1, 1, b"FS_PILOT_INPUT", 1,
                                      mavlink.MAV_PARAM_TYPE_INT32))
    run.until("FS_PILOT_INPUT 1", lambda: any(
        m.param_id == "FS_PILOT_INPUT" and m.param_value == 1 for m in gcs.of("PARAM_VALUE")))
    gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    run.until("armed", lambda: gcs.of("HEARTBEAT")[-1].base_mode & ARMED_BIT)
    sticks()
    run.step(feed=True)
    stopped_tick = sensor.ticks
    lost = lambda: [m for m in gcs.of("STATUSTEXT")  # noqa: E731
                    if m.text == "Lost manual control"]
    deadline = time.monotonic() + 10.0
    while not lost():
        assert time.monotonic() < deadline, ap.stderr()
        beat()
        run.step(feed=True)
    waited_s = (sensor.ticks - stopped_tick) * TICK_S
    assert 3.0 - 0.1 <= waited_s <= 3.0 + 0.3, waited_s         # sensor time, one batch
    assert lost()[0].severity == 2
    seen = len(gcs.of("HEARTBEAT"))
    run.until("a HEARTBEAT after the loss", lambda: len(gcs.of("HEARTBEAT")) > seen)
    hb = gcs.of("HEARTBEAT")[-1]
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL and hb.base_mode & ARMED_BIT
    sticks()
    seen = len(gcs.of("HEARTBEAT"))
    run.until("two HEARTBEATs with sticks back", lambda: len(gcs.of("HEARTBEAT")) > seen + 1)
    assert gcs.of("HEARTBEAT")[-1].system_status == mavlink.MAV_STATE_ACTIVE


# ----------------------------------------------------------------------------- bad configs

def _run_to_exit(procs, config: Path):
    ap = procs.start("autopilot.main", "--vehicle-config", config, "--connect-timeout", "1",
                     name="autopilot")
    code = ap.wait(15.0)
    lines = [ln for ln in ap.stderr().splitlines() if ln.strip()]
    return code, lines, ap.stderr()


def test_a_missing_output_device_exits_1_naming_it(tmp_path, procs, bench):
    sensor, _, gcs = bench
    missing = str(tmp_path / "ttyNOPE")
    config = write_config(tmp_path, sensor.device, serial_output(tmp_path, missing), gcs.port)
    code, lines, err = _run_to_exit(procs, config)
    assert code == 1, err
    assert len(lines) == 1, err
    assert lines[0].startswith("[autopilot] cannot open the thruster output")
    assert missing in lines[0]
    assert "Traceback" not in err


def test_an_unknown_key_exits_2_naming_it(tmp_path, procs, bench):
    sensor, board, gcs = bench
    config = write_config(tmp_path, sensor.device, serial_output(tmp_path, board.device),
                          gcs.port)
    cfg = yaml.safe_load(config.read_text())
    cfg["sensor_board"]["baud_rate"] = cfg["sensor_board"].pop("baudrate")   # a misspelt key
    config.write_text(yaml.safe_dump(cfg, sort_keys=False))
    code, lines, err = _run_to_exit(procs, config)
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("[autopilot] configuration error") and "baud_rate" in lines[0]
    assert str(config) in lines[0] and "Traceback" not in err
