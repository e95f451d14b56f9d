"""rov-can-monitor on python-can virtual buses: decoded lines, JSON, summary, exit codes."""
import io
import itertools
import json
import re
import uuid

import can
import dronecan
import pytest

from autopilot.protocol import dronecan_codec as codec
from autopilot.tools import can_monitor as cm


def send(bus, frames):
    for f in frames:
        bus.send(f)


def ticks(step=0.001):
    """A clock that advances ``step`` per call."""
    counter = itertools.count()
    return lambda: next(counter) * step


def traffic():
    return (codec.encode_raw_command([0.5, -0.25, 0.0, 0.0, 0.0, 0.0], 10, 3)
            + codec.encode_esc_status(0, 20, 1, rpm=1200, voltage=12.1, current=3.2,
                                      temperature_k=300.0, error_count=2)
            + codec.encode_node_status(12.7, codec.HEALTH_OK, codec.MODE_OPERATIONAL, 20, 2))


def run(rx, **kw):
    out = io.StringIO()
    n = cm.monitor(rx, out, **kw)
    return n, out.getvalue().splitlines()


def test_decoded_lines(buses):
    tx, rx = buses
    send(tx, traffic())
    n, lines = run(rx, count=3, clock=ticks())
    assert n == 3 and len(lines) == 4
    for line in lines[:3]:
        assert re.match(r"^\d+\.\d{3} node ", line)
    body = [line.split(" ", 1)[1] for line in lines[:3]]
    assert body == ["node 10 RawCommand cmd=[4096, -2048, 0, 0, 0, 0]",
                    "node 20 esc.Status esc 0 rpm 1200 12.1 V 3.2 A 26.9 C errors 2",
                    "node 20 NodeStatus uptime 12 s health OK mode OPERATIONAL"]
    assert lines[3] == "--- 6 frames, 3 transfers, 0 CRC errors, 0 other drops"


def test_json_lines(buses):
    tx, rx = buses
    send(tx, traffic())
    _, lines = run(rx, count=3, as_json=True, raw=True)
    objs = [json.loads(line) for line in lines]
    frames = [o for o in objs if "frame" in o]
    transfers = [o for o in objs if "node" in o]
    assert len(frames) == 6 and frames[0]["frame"]["extended"] is True
    assert [(o["node"], o["name"]) for o in transfers] == [
        (10, "RawCommand"), (20, "esc.Status"), (20, "NodeStatus")]
    assert transfers[0]["type"] == codec.RAW_COMMAND
    assert transfers[0]["fields"] == {"cmd": [4096, -2048, 0, 0, 0, 0]}
    status = transfers[1]["fields"]
    assert status["rpm"] == 1200 and status["temperature"] == 300.0 and status["esc_index"] == 0
    assert transfers[2]["fields"]["uptime_sec"] == 12
    assert all(isinstance(o.get("t", 0.0), float) for o in objs)
    assert objs[-1]["summary"]["transfers"] == 3 and objs[-1]["summary"]["frames"] == 6


def test_raw_text_lines(buses):
    tx, rx = buses
    frame = codec.encode_node_status(1, 0, 0, 20, 0)[0]
    send(tx, [frame])
    _, lines = run(rx, count=1, raw=True)
    assert lines[0].endswith(f"frame {frame.arbitration_id:08X} [8] "
                             + bytes(frame.data).hex(" ").upper())
    assert "NodeStatus" in lines[1]


def test_corrupted_multiframe_transfer_is_counted(buses):
    tx, rx = buses
    bad = codec.encode_raw_command([0.1] * 6, 10, 4)            # two frames
    assert len(bad) == 2
    data = bytearray(bad[1].data)
    data[0] ^= 0xFF                                             # payload, not the tail byte
    bad[1] = can.Message(arbitration_id=bad[1].arbitration_id, data=bytes(data),
                         is_extended_id=True)
    send(tx, bad + codec.encode_node_status(3, 0, 0, 20, 1))
    n, lines = run(rx, count=1)
    assert n == 1 and "NodeStatus" in lines[0]
    assert lines[-1] == "--- 3 frames, 1 transfers, 1 CRC errors, 0 other drops"


def test_other_drops_in_the_summary():
    stats = codec.ReassemblyStats(transfers=4, crc_errors=1, incomplete=2, orphans=3)
    assert cm.summary(stats, 20) == ("--- 20 frames, 4 transfers, 1 CRC errors, 2 other drops "
                                     "(incomplete 2); orphans 3")


def test_count_stops_and_duration_ends(buses):
    tx, rx = buses
    send(tx, traffic() + traffic())
    n, lines = run(rx, count=2)
    assert n == 2 and len(lines) == 3
    n, lines = run(rx, duration_s=0.2)                          # the rest, then time is up
    assert n == 4 and lines[-1].startswith("--- 7 frames, 4 transfers")
    n, lines = run(rx, duration_s=0.05)
    assert n == 0 and lines == ["--- 0 frames, 0 transfers, 0 CRC errors, 0 other drops"]


def test_ctrl_c_prints_the_summary():
    class Interrupted:
        def recv(self, timeout=None):
            raise KeyboardInterrupt

    out = io.StringIO()
    assert cm.monitor(Interrupted(), out) == 0
    assert out.getvalue().startswith("--- 0 frames")


def test_other_types_by_name():
    level = dronecan.uavcan.protocol.debug.LogLevel(value=2)
    log = dronecan.uavcan.protocol.debug.LogMessage(level=level, source="esc", text="hot")
    d = codec.Decoded(codec.type_name(log), 30, log)
    assert cm.describe(d) == "node 30 debug.LogMessage level={value=2} source='esc' text='hot'"
    assert cm.as_dict(d)["fields"] == {"level": {"value": 2}, "source": "esc", "text": "hot"}
    mag = dronecan.uavcan.equipment.ahrs.MagneticFieldStrength(
        magnetic_field_ga=[0.5, float("nan"), 0.25])
    d = codec.Decoded(codec.type_name(mag), 31, mag)
    assert cm.describe(d).startswith("node 31 ahrs.MagneticFieldStrength "
                                     "magnetic_field_ga=[0.5, nan, 0.25]")
    assert cm.as_dict(d)["fields"]["magnetic_field_ga"] == [0.5, None, 0.25]
    json.dumps(cm.as_dict(d), allow_nan=False)
    assert cm.short_name("ardupilot.indication.Button") == "ardupilot.indication.Button"


def test_main_on_a_virtual_bus(capsys):
    channel = f"can-monitor-{uuid.uuid4().hex}"
    assert cm.main(["--interface", "virtual", "--channel", channel, "--duration", "0.05"]) == 0
    assert capsys.readouterr().out.startswith("--- 0 frames")


def test_main_bad_interface(capsys):
    assert cm.main(["--interface", "nosuchbackend", "--channel", "x", "--duration", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("rov-can-monitor: cannot open nosuchbackend bus 'x':")
    assert "nosuchbackend" in err and "\n" not in err


def test_udp_multicast_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        cm.main(["--interface", "udp_multicast", "--channel", "239.74.163.2"])
    assert exc.value.code == 2
    assert "udp_multicast is refused" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--count", "0"], ["--duration", "-1"], ["--bitrate", "x"]])
def test_bad_arguments(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cm.main(["--interface", "virtual"] + argv)
    assert exc.value.code == 2
