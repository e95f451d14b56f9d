"""The framed serial protocol to the thruster board (docs/serial_protocol.md) and SerialOutput."""
import math
import os
import random
import select
import struct
import threading
import time
import tty

import pytest

from autopilot.outputs.serial_link import SerialOutput
from autopilot.protocol.serial_frames import (
    BOARD_FLAG_WATCHDOG, MSG_COMMAND, AckFrame, CommandFrame, FrameParser, NackFrame,
    StatusFrame, ThrusterStatus, crc16_ccitt_false, encode_ack, encode_command,
    encode_frame, encode_nack, encode_status,
)

STATUS_6 = [ThrusterStatus(rpm=100 * i - 250, voltage_mV=16000 + i, current_mA=1500 + 10 * i,
                           temperature_C=20 + i, faults=i & 1) for i in range(6)]


# ------------------------------------------------------------------------------ encoding

def test_crc_is_ccitt_false():
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    data = bytes(random.Random(1).randrange(256) for _ in range(300))
    assert crc16_ccitt_false(data) == _bitwise_ccitt_false(data)      # the definition
    assert crc16_ccitt_false(b"") == 0xFFFF


def _bitwise_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_worked_example_of_the_doc():
    frame = encode_command(7, [0.5, -0.25], True)
    assert frame == bytes.fromhex("A5 06 07 01 02 00 40 00 E0 01 CC D8")
    status = encode_status(3, [ThrusterStatus(1200, 16000, 2500, 31, 0)], BOARD_FLAG_WATCHDOG)
    assert status == bytes.fromhex("A5 0A 03 02 01 B0 04 80 3E C4 09 1F 00 01 48 15")


def test_round_trip_all_message_types():
    cmd = [1.0, -1.0, 0.0, 0.123, -0.5, 0.999]
    stream = (encode_command(255, cmd, True) + encode_command(0, cmd, False)
              + encode_status(9, STATUS_6, BOARD_FLAG_WATCHDOG) + encode_status(10, [], 0)
              + encode_ack(1, 255, MSG_COMMAND) + encode_nack(2, 4, MSG_COMMAND, 3))
    p = FrameParser()
    out = p.feed(stream)
    assert [type(f) for f in out] == [CommandFrame, CommandFrame, StatusFrame, StatusFrame,
                                      AckFrame, NackFrame]
    a, b, s, s0, ack, nack = out
    assert (a.seq, a.armed, b.seq, b.armed) == (255, True, 0, False)
    assert a.commands == pytest.approx(cmd, abs=1 / 32767)
    assert (s.seq, s.thrusters, s.watchdog_tripped) == (9, tuple(STATUS_6), True)
    assert (s0.thrusters, s0.flags) == ((), 0)
    assert (ack.acked_seq, ack.acked_type) == (255, MSG_COMMAND)
    assert (nack.acked_seq, nack.reason) == (4, 3)
    assert (p.frames, p.bad_frames, p.skipped_bytes, p.pending) == (6, 0, 0, 0)


def test_nan_and_out_of_range_commands_clipped_or_zeroed():
    frame = encode_command(0, [math.nan, 2.0, -7.0, math.inf, -math.inf, 0.25], True)
    (cmd,) = FrameParser().feed(frame)
    assert cmd.commands == pytest.approx([0.0, 1.0, -1.0, 0.0, 0.0, 0.25], abs=1 / 32767)
    raw = frame[5:5 + 12]
    assert int.from_bytes(raw[2:4], "little", signed=True) == 32767
    assert int.from_bytes(raw[4:6], "little", signed=True) == -32767


def test_status_fields_saturate():
    wild = ThrusterStatus(rpm=10 ** 6, voltage_mV=-5, current_mA=70000, temperature_C=300,
                          faults=0x1FF)
    (s,) = FrameParser().feed(encode_status(0, [wild]))
    assert s.thrusters[0] == ThrusterStatus(32767, 0, 65535, 127, 0xFF)


# ------------------------------------------------------------------------------ parsing

def test_garbage_between_frames_is_skipped():
    rng = random.Random(5)
    frames = [encode_command(i, [rng.uniform(-1, 1) for _ in range(6)], True) for i in range(20)]
    frames += [encode_status(i, STATUS_6, 0) for i in range(20, 40)]
    rng.shuffle(frames)
    stream = bytearray()
    for f in frames:
        junk = bytearray(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        for _ in range(rng.randrange(0, 4)):     # stray start bytes, some with plausible headers
            junk.insert(rng.randrange(len(junk) + 1), 0xA5)
        if rng.random() < 0.3:
            junk += bytes((0xA5, 0x0E, 0x00, 0x01, 0x06))   # a COMMAND header, then nothing
        stream += junk + f
    stream += bytes((0xA5, 0x06))                           # a dangling start at the very end
    p = FrameParser()
    out = []
    pos = 0
    while pos < len(stream):                                # in uneven reads
        n = rng.randrange(1, 64)
        out += p.feed(bytes(stream[pos:pos + n]))
        pos += n
    assert [f.seq for f in out] == [f[2] for f in frames]
    assert p.pending <= 2


def test_adversarial_header_does_not_hold_up_the_next_frame():
    # a plausible header claiming a 254-byte STATUS... the real frame right behind it is
    # decoded at once, not after 260 more bytes
    fake = bytes((0xA5, 2 + 8 * 31, 0x00, 0x02, 31))
    real = encode_command(42, [0.1, 0.2], True)
    p = FrameParser()
    (f,) = p.feed(fake + real)
    assert f.seq == 42 and p.truncated == 1 and p.pending == 0


def test_corrupted_crc_rejected_and_counted():
    good = encode_status(1, STATUS_6, 0)
    bad = bytearray(encode_status(2, STATUS_6, 0))
    bad[-1] ^= 0x40
    flipped = bytearray(encode_command(3, [0.5] * 6, True))
    flipped[7] ^= 0x01                                     # a payload bit, CRC left as is
    p = FrameParser()
    out = p.feed(good + bytes(bad) + bytes(flipped) + encode_command(4, [0.0] * 6, False))
    assert [f.seq for f in out] == [1, 4]
    assert p.crc_errors == 2 and p.truncated == 0 and p.bad_frames == 2


def test_truncated_frame_dropped_and_the_next_decoded():
    whole = encode_status(1, STATUS_6, 0)
    cut = whole[:len(whole) // 2]                           # lost tail
    p = FrameParser()
    out = p.feed(cut + encode_command(2, [0.3] * 6, True) + encode_command(3, [0.3] * 6, True))
    assert [f.seq for f in out] == [2, 3]
    assert p.truncated == 1 and p.bad_frames == 1


def test_frame_split_across_reads_reassembled():
    stream = encode_status(5, STATUS_6, BOARD_FLAG_WATCHDOG) + encode_command(6, [0.7] * 6, True)
    p = FrameParser()
    out = []
    for b in stream:                                        # one byte at a time
        out += p.feed(bytes((b,)))
    out += p.feed(b"")
    assert [f.seq for f in out] == [5, 6]
    assert out[0].thrusters == tuple(STATUS_6)
    p2 = FrameParser()
    assert p2.feed(stream[:3]) == [] and p2.feed(stream[3:40]) == []
    assert [f.seq for f in p2.feed(stream[40:])] == [5, 6]


def test_parser_never_raises():
    rng = random.Random(11)
    p = FrameParser()
    for _ in range(300):
        p.feed(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 80))))
    p.feed(None)
    p.feed("text")
    p.feed(memoryview(b"\xa5\x02"))
    assert p.pending <= 261
    assert [f.seq for f in p.feed(encode_frame(0, 0x77, b"x") + encode_ack(9, 1, 1))][-1:] == [9]


# ------------------------------------------------------------------------------ SerialOutput

class LoopPort:
    """An in-memory port: what is written goes to ``written``; ``incoming`` is read."""

    def __init__(self):
        self.written = bytearray()
        self.incoming = bytearray()
        self.fail = False

    def write(self, data):
        if self.fail:
            raise OSError("unplugged")
        self.written += data
        return len(data)

    def read(self, n):
        data, self.incoming[:n] = bytes(self.incoming[:n]), b""
        return data


def test_serial_output_commands():
    port = LoopPort()
    out = SerialOutput(port, 4)
    out.send(0.0, [0.5, -0.5, 1.5, math.nan], True)
    out.send(0.005, [0.5, -0.5, 0.5, 0.5], False)
    out.send(0.010, [0.1, 0.2], True)                       # short: padded with zeros
    out.stop()
    frames = FrameParser().feed(bytes(port.written))
    assert [f.seq for f in frames] == [0, 1, 2, 3]
    assert frames[0].armed and frames[0].commands == pytest.approx([0.5, -0.5, 1.0, 0.0],
                                                                   abs=1e-4)
    assert not frames[1].armed and frames[1].commands == (0.0,) * 4
    assert frames[2].commands == pytest.approx([0.1, 0.2, 0.0, 0.0], abs=1e-4)
    assert not frames[3].armed and frames[3].commands == (0.0,) * 4
    assert out.nonfinite_commands == 1
    port.fail = True
    out.send(0.02, [0.0] * 4, True)                         # counted, not raised
    assert out.write_errors == 1 and isinstance(out.last_error, OSError)


def test_serial_output_status_table_and_silence():
    port = LoopPort()
    out = SerialOutput(port, 6)
    assert out.silent(0.0, 0.25)
    port.incoming += b"\x00\xa5junk" + encode_status(10, STATUS_6, 0)
    port.incoming += encode_status(13, STATUS_6, BOARD_FLAG_WATCHDOG)[:9]
    out.poll(1.0)
    assert out.thrusters[2].status == STATUS_6[2] and out.thrusters[2].last_seen_s == 1.0
    assert not out.silent(1.2, 0.25) and out.silent(1.3, 0.25)
    port.incoming += encode_status(13, STATUS_6, BOARD_FLAG_WATCHDOG)[9:]
    out.poll(1.4)
    assert out.watchdog_tripped and out.watchdog_trips == 1
    assert out.status_lost == 2                             # 11 and 12 never arrived
    assert out.faults == {1: 1, 3: 1, 5: 1}
    assert out.thrusters[0].last_seen_s == 1.4 and not out.silent(1.5, 0.25)


# ------------------------------------------------------------------------------ over a pty

class BoardStandIn(threading.Thread):
    """Answers each COMMAND with a STATUS: rpm = 3000 x command when armed, 0 otherwise."""

    def __init__(self, fd):
        super().__init__(daemon=True)
        self.fd = fd
        self.parser = FrameParser()
        self.commands = []
        self.seq = 0
        self.running = True

    def run(self):
        while self.running:
            ready, _, _ = select.select([self.fd], [], [], 0.02)
            if not ready:
                continue
            try:
                data = os.read(self.fd, 1024)
            except OSError:
                return
            for f in self.parser.feed(data):
                if not isinstance(f, CommandFrame):
                    continue
                self.commands.append(f)
                rpm = [round(3000 * c) if f.armed else 0 for c in f.commands]
                reply = encode_status(self.seq, [ThrusterStatus(r, 16000, 100 + abs(r), 25, 0)
                                                 for r in rpm], 0)
                self.seq = (self.seq + 1) & 0xFF
                os.write(self.fd, reply)


def test_end_to_end_over_a_pty():
    serial = pytest.importorskip("serial")
    master, slave = os.openpty()
    tty.setraw(slave)
    tty.setraw(master)
    port = serial.Serial(os.ttyname(slave), baudrate=115200, timeout=0)
    board = BoardStandIn(master)
    board.start()
    out = SerialOutput(port, 6)
    try:
        t0 = time.monotonic()
        for k in range(40):
            cmd = [0.1 * (i - 2) + 0.001 * k for i in range(6)]
            out.send(time.monotonic() - t0, cmd, armed=True)
            time.sleep(0.005)
            out.poll()
        deadline = time.monotonic() + 1.0
        while len(board.commands) < 40 or out.last_status_seq != 39:
            assert time.monotonic() < deadline, "the board stand-in did not answer"
            out.poll()
            time.sleep(0.002)
        assert [c.seq for c in board.commands] == list(range(40))
        assert all(c.armed for c in board.commands)
        assert board.commands[-1].commands == pytest.approx(cmd, abs=1e-4)
        assert [out.thrusters[i].status.rpm for i in range(6)] == [round(3000 * c) for c in
                                                                   board.commands[-1].commands]
        assert out.parser.bad_frames == 0 and out.status_lost == 0
        now = time.monotonic()
        assert not out.silent(now, 0.25)
        out.stop()
        deadline = time.monotonic() + 1.0
        while len(board.commands) < 41:
            assert time.monotonic() < deadline
            time.sleep(0.002)
        assert not board.commands[-1].armed and board.commands[-1].commands == (0.0,) * 6
        board.running = False
        board.join(1.0)
        deadline = time.monotonic() + 1.0
        while out.last_status_seq != 40:                    # the answer to stop()
            assert time.monotonic() < deadline
            out.poll()
            time.sleep(0.002)
        assert all(out.thrusters[i].status.rpm == 0 for i in range(6))
        assert out.silent(time.monotonic() + 0.3, 0.25)
    finally:
        board.running = False
        board.join(1.0)
        port.close()
        os.close(master)
        os.close(slave)


def _damaged(rng: random.Random, frame: bytes) -> bytes:
    """A frame as a read may bring it: whole, a bit flipped, cut short, or beside noise."""
    data = bytearray(frame)
    r = rng.random()
    if r < 0.2:
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    elif r < 0.3:
        del data[rng.randrange(1, len(data)):]
    elif r < 0.4:
        data[rng.randrange(len(data) + 1):0] = bytes(rng.randrange(256) for _ in range(3))
    return bytes(data)


def test_a_read_of_one_frame_decodes_as_the_buffered_parse():
    """A read that is one whole frame, into an empty parser (the usual one, every tick), is
    decoded from its bytes with no buffer: the same frames, counters and held bytes as the
    buffered parse (what a bytearray goes through) over whole, damaged and noisy reads."""
    rng = random.Random(5)
    for _ in range(4000):
        frame = rng.choice([
            encode_command(rng.randrange(256), [rng.uniform(-1.2, 1.2)
                                                for _ in range(rng.randrange(1, 9))],
                           rng.random() < 0.5),
            encode_status(rng.randrange(256), STATUS_6[:rng.randrange(1, 7)], rng.randrange(4)),
            encode_ack(rng.randrange(256), rng.randrange(256), MSG_COMMAND),
            encode_nack(rng.randrange(256), rng.randrange(256), MSG_COMMAND, 3)])
        data = _damaged(rng, frame)
        fast, buffered = FrameParser(), FrameParser()
        assert fast.feed(data) == buffered.feed(bytearray(data))
        assert (fast.frames, fast.crc_errors, fast.truncated, fast.skipped_bytes,
                fast.pending) == (buffered.frames, buffered.crc_errors, buffered.truncated,
                                  buffered.skipped_bytes, buffered.pending)


def test_commands_are_clipped_rounded_and_sent_as_the_driver_counts_them():
    """COMMAND's int16s are round(clip(c, -1, 1) * 32767), 0 for what is not finite, and the
    driver's frame is the encoder's for the same values (the non-finite ones counted)."""
    rng = random.Random(8)
    specials = [math.nan, math.inf, -math.inf, 1.0, -1.0, 0.5 / 32767, -1.5 / 32767, 2.0]
    for seq in range(500):
        values = [rng.choice(specials) if rng.random() < 0.3 else rng.uniform(-1.5, 1.5)
                  for _ in range(6)]
        frame = encode_command(seq, values, True)
        raw = struct.unpack("<6h", frame[5:17])
        assert list(raw) == [int(round(min(1.0, max(-1.0, v)) * 32767)) if math.isfinite(v)
                             else 0 for v in values]
        port = LoopPort()
        out = SerialOutput(port, 6)
        out.seq = seq
        out.send(0.0, values, True)
        assert bytes(port.written) == frame
        assert out.nonfinite_commands == sum(not math.isfinite(v) for v in values)
