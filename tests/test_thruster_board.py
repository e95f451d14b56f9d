"""The simulated serial thruster board on a real pty and on a Unix-domain socket (its
``unix://`` URL through pySerial), against the autopilot's SerialOutput."""
from __future__ import annotations

import errno
import os
import time

import pytest
import serial

from autopilot.protocol import serial_frames as sl
from autopilot.outputs.serial_link import SerialOutput, open_port
from autopilot.outputs.serial_urls.protocol_unix import socket_address
from sitl import thruster_board
from sitl.thruster_board import BoardSocket, SimThrusterBoard, close_pty, open_pty

N = 6
STEP_S = 0.005                   # the 200 Hz control rate
LSB = 1.0 / sl.SCALE
DEADLINE_S = 1.0                 # wall time a pty transfer may take (it is a kernel work queue)


@pytest.fixture
def pty_link():
    """(board, autopilot SerialOutput, slave path) over a fresh pty."""
    master, slave_path = open_pty()
    port = serial.Serial(slave_path, timeout=0)
    board = SimThrusterBoard(master, N)
    yield board, SerialOutput(port, n_thrusters=N), slave_path
    port.close()
    board.close()


@pytest.fixture
def socket_link():
    """(board, autopilot SerialOutput, the board's BoardSocket) over a fresh Unix-domain socket,
    the autopilot's port opened from the URL as ``--serial-device`` opens it."""
    sock = BoardSocket()
    board = SimThrusterBoard(-1, N)
    port = open_port(sock.url)
    sock.connect(board)                      # the connection the autopilot just made
    assert board.fd >= 0
    yield board, SerialOutput(port, n_thrusters=N), sock
    port.close()
    sock.close(board)


@pytest.fixture(params=["pty", "socket"])
def link(request):
    """The board and the autopilot's output over each of the SITL's serial links."""
    return request.getfixturevalue(f"{request.param}_link")


def wait_for(condition, what: str) -> None:
    """Poll ``condition`` until it holds: the pty hands bytes over asynchronously."""
    deadline = time.monotonic() + DEADLINE_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.0005)


def take(board: SimThrusterBoard, now_s: float, count: int) -> None:
    """Service the board at ``now_s`` until it has applied ``count`` more COMMANDs."""
    applied = 0

    def done() -> bool:
        nonlocal applied
        applied += board.service(now_s)
        return applied >= count

    wait_for(done, f"{count} COMMANDs")


def receive(out: SerialOutput, now_s: float, kind, count: int = 1) -> list:
    """Poll the autopilot side until ``count`` frames of type ``kind`` arrived; returns them."""
    got: list = []

    def done() -> bool:
        got.extend(f for f in out.poll(now_s) if isinstance(f, kind))
        return len(got) >= count

    wait_for(done, f"{count} {kind.__name__}")
    return got


def publish(board: SimThrusterBoard, now_s: float, rpm=None) -> bool:
    return board.publish_status(now_s, rpm or [1000.0] * N, [2.0] * N, 15.8, 25.0)


def test_commands_arrive_and_the_sequence_matches(link):
    board, out, _ = link
    assert board.last_command_seq is None and board.commands(0.0) == [0.0] * N
    cmd = [0.1, -0.2, 0.3, -0.4, 0.5, -1.0]
    for k in range(3):
        seq = out.seq
        out.send(k * STEP_S, [c * (k + 1) / 3 for c in cmd], armed=True)
    take(board, 2 * STEP_S, 3)
    assert board.last_command_seq == seq == 2
    assert board.commands(2 * STEP_S) == pytest.approx(cmd, abs=LSB)
    assert board.parser.bad_frames == 0 and board.nacks_sent == 0


def test_disarmed_commands_drive_zero(link):
    board, out, _ = link
    out.send(0.0, [0.5] * N, armed=False)            # SerialOutput zeroes them itself
    take(board, 0.0, 1)
    assert board.commands(0.0) == [0.0] * N
    out.port.write(sl.encode_command(9, [0.5] * N, armed=False))   # values, but flag clear
    take(board, 0.0, 1)
    assert board.last_command_seq == 9 and board.commands(0.0) == [0.0] * N


def test_count_mismatch_is_nacked_and_not_applied(link):
    board, out, _ = link
    short = SerialOutput(out.port, n_thrusters=4)
    seq = short.seq
    short.send(0.0, [0.5] * 4, armed=True)
    wait_for(lambda: board.service(0.0) == 0 and board.nacks_sent == 1, "the NACK")
    (nack,) = receive(out, 0.0, sl.NackFrame)
    assert (nack.acked_seq, nack.acked_type, nack.reason) == (seq, sl.MSG_COMMAND,
                                                              sl.NACK_BAD_COUNT)
    assert board.commands_applied == 0 and board.last_command_seq is None


def test_garbage_between_frames_is_skipped(link):
    board, out, _ = link
    out.port.write(b"\x00\x13\xa5\x37 line noise \xa5\xa5\x01")
    out.send(0.0, [0.25] * N, armed=True)
    out.port.write(b"\xff\xa5\x02\x01\xa5")
    out.send(STEP_S, [-0.25] * N, armed=True)
    take(board, STEP_S, 2)
    assert board.commands(STEP_S) == pytest.approx([-0.25] * N, abs=LSB)
    assert board.parser.skipped_bytes > 0 and board.parser.crc_errors == 0


def test_watchdog_trips_after_250ms_and_is_reported_in_status(link):
    board, out, _ = link
    out.send(0.0, [0.5] * N, armed=True)
    take(board, 0.0, 1)
    assert board.commands(0.25) == pytest.approx([0.5] * N, abs=LSB)
    assert publish(board, 0.25)
    (status,) = receive(out, 0.25, sl.StatusFrame)
    assert not status.watchdog_tripped
    assert board.commands(0.26) == [0.0] * N and board.watchdog_trips == 1
    assert publish(board, 0.27)
    (status,) = receive(out, 0.27, sl.StatusFrame)
    assert status.watchdog_tripped and out.watchdog_tripped and out.watchdog_trips == 1
    assert board.commands(0.5) == [0.0] * N and board.watchdog_trips == 1   # one per silence
    out.send(0.5, [0.5] * N, armed=True)
    take(board, 0.5, 1)
    assert board.commands(0.5) == pytest.approx([0.5] * N, abs=LSB)
    assert publish(board, 0.5)
    (status,) = receive(out, 0.5, sl.StatusFrame)
    assert not status.watchdog_tripped and not out.watchdog_tripped


def test_a_trip_that_cleared_before_any_status_is_still_reported_once(link):
    board, out, _ = link
    out.send(0.0, [0.5] * N, armed=True)
    take(board, 0.0, 1)
    assert publish(board, 0.0)
    receive(out, 0.0, sl.StatusFrame)
    assert board.commands(0.3) == [0.0] * N                          # tripped, no STATUS due
    out.send(0.3, [0.5] * N, armed=True)
    take(board, 0.3, 1)                                              # and cleared
    assert not board.watchdog_tripped
    assert publish(board, 0.31) and publish(board, 0.35)
    first, second = receive(out, 0.35, sl.StatusFrame, 2)
    assert first.watchdog_tripped and not second.watchdog_tripped
    assert out.watchdog_trips == 1


def test_fault_bits_reach_the_autopilot(link):
    board, out, _ = link
    out.send(0.0, [0.5] * N, armed=True)
    take(board, 0.0, 1)
    board.fail(2, "fault")
    board.fail(4, "silent")
    assert board.commands(0.0) == pytest.approx([0.5, 0.5, 0.0, 0.5, 0.0, 0.5], abs=LSB)
    assert publish(board, 0.0, rpm=[1200.0] * N)
    (status,) = receive(out, 0.0, sl.StatusFrame)
    assert out.faults == {2: sl.FAULT_STALL | sl.FAULT_OVERCURRENT, 4: sl.FAULT_ESC_NO_RESPONSE}
    assert status.thrusters[4] == sl.ThrusterStatus(faults=sl.FAULT_ESC_NO_RESPONSE)
    assert status.thrusters[0] == sl.ThrusterStatus(1200, 15800, 2000, 25, 0)
    board.fail(2, None)
    board.fail(4, None)
    assert publish(board, 0.02)
    receive(out, 0.02, sl.StatusFrame)
    assert out.faults == {}
    with pytest.raises(ValueError):
        board.fail(N, "fault")


def test_status_at_50hz_with_consecutive_sequence_numbers(link):
    board, out, _ = link
    got: list = []
    for k in range(200):                                             # 1 s at 200 Hz
        t = k * STEP_S
        out.send(t, [0.1] * N, armed=True)
        board.service(t)
        publish(board, t)
        got += [f for f in out.poll(t) if isinstance(f, sl.StatusFrame)]
    assert board.status_sent == 50
    got += receive(out, 1.0, sl.StatusFrame, 50 - len(got))        # any still in the pty
    assert len(got) == 50 and out.status_lost == 0 and out.parser.bad_frames == 0
    assert board.write_errors == 0


def command_lands_then_the_line_fills(board: SimThrusterBoard, port) -> None:
    """A COMMAND from a new SerialOutput on ``port`` is applied; then, with nobody reading, the
    board's STATUS fill the line until a write fails (EAGAIN): counted, never raised."""
    SerialOutput(port, n_thrusters=N).send(0.0, [0.3] * N, armed=True)
    take(board, 0.0, 1)
    assert board.commands(0.0) == pytest.approx([0.3] * N, abs=LSB)
    errors = board.write_errors
    for k in range(200000):
        publish(board, k * 0.02)
        if board.write_errors > errors:
            break
    assert board.write_errors > errors


def test_reopened_slave_and_a_full_pty_never_raise(pty_link):
    board, out, slave_path = pty_link
    out.port.close()                         # the autopilot restarts: the master sees no EIO
    assert board.service(0.0) == 0
    with serial.Serial(slave_path, timeout=0) as port:
        command_lands_then_the_line_fills(board, port)


def test_a_restarted_autopilot_connects_again_and_a_full_socket_never_raises(socket_link):
    board, out, sock = socket_link
    out.port.close()                         # the autopilot stops: the board reads EOF
    assert board.service(0.0) == 0 and board.hung_up
    assert sock.fds() == [sock.conn]         # until the next service lets the old one go
    publish(board, 0.0)                      # to a closed socket: counted, not raised
    port = open_port(sock.url)               # the autopilot again
    try:
        sock.connect(board)                  # drops the closed one, takes the new one
        assert not board.hung_up and sock.fds() == [sock.conn]
        command_lands_then_the_line_fills(board, port)
    finally:
        port.close()


def test_an_autopilot_gone_with_status_unread_is_a_hang_up_not_an_error(socket_link):
    board, out, sock = socket_link
    for k in range(5):
        publish(board, k * 0.02)                 # STATUS the autopilot never reads
    out.port.close()                             # Linux resets the board's end (ECONNRESET)
    assert board.service(0.1) == 0 and board.hung_up
    sock.connect(board)
    assert board.fd == -1 and sock.fds() == [sock.listener]


def test_a_socket_board_with_no_autopilot_waits_on_its_listener():
    sock = BoardSocket()
    board = SimThrusterBoard(-1, N)
    try:
        sock.connect(board)                  # nobody there: nothing taken, nothing raised
        assert board.fd == -1 and sock.fds() == [sock.listener]
        assert board.service(0.0) == 0
        publish(board, 0.0)
        assert board.write_errors == 0       # frames to nobody, as a UART with nothing on it
    finally:
        sock.close(board)


def test_the_unix_url_names_the_socket_and_a_wrong_one_is_a_clear_error():
    assert socket_address("unix://@osmc-rov-serial-1-0") == "\0osmc-rov-serial-1-0"
    assert socket_address("unix:///run/board.sock") == "/run/board.sock"
    with pytest.raises(serial.SerialException, match="unix://@NAME"):
        socket_address("unix://")
    with pytest.raises(serial.SerialException, match="osmc-rov-nobody"):
        open_port("unix://@osmc-rov-nobody-listens")


def test_close_pty_closes_both_ends():
    master, _ = open_pty()
    slave = thruster_board._slave_fds[master]
    close_pty(master)
    close_pty(master)                        # twice is harmless
    for fd in (master, slave):
        with pytest.raises(OSError):
            os.fstat(fd)


def test_a_master_without_slave_reads_eio_as_nothing():
    master, slave = os.openpty()             # not open_pty: nobody keeps the slave open
    os.close(slave)
    os.set_blocking(master, False)
    board = SimThrusterBoard(master, N)
    try:
        with pytest.raises(OSError) as exc:
            os.read(master, 1)
        assert exc.value.errno == errno.EIO
        assert board.service(0.0) == 0
    finally:
        board.close()
