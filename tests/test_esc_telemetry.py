"""ESC_STATUS / ESC_INFO telemetry and the ESC rule of SYS_STATUS, packed and parsed back."""
import math

import pytest

from autopilot.protocol import mavlink_dialect as dialect  # noqa: E402
from autopilot.protocol.mavlink_dialect import mavlink  # noqa: E402
from pymavlink.generator import mavparse  # noqa: E402

from autopilot.mavlink import telemetry as tm  # noqa: E402
from autopilot.mavlink.telemetry import Snapshot, Telemetry  # noqa: E402
from autopilot.messages import Estimate, ThrusterReport, VehicleState  # noqa: E402
from autopilot.core.vehicle import Vehicle  # noqa: E402

MOTORS = mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS

# mavlink/mavlink message_definitions/v1.0/common.xml, ids 290 and 291 (descriptions cut)
COMMON_XML = """<?xml version="1.0"?>
<mavlink><version>3</version><dialect>0</dialect><enums/><messages>
<message id="290" name="ESC_INFO"><description>.</description>
  <field type="uint8_t" name="index" instance="true">.</field>
  <field type="uint64_t" name="time_usec" units="us">.</field>
  <field type="uint16_t" name="counter">.</field>
  <field type="uint8_t" name="count">.</field>
  <field type="uint8_t" name="connection_type" enum="ESC_CONNECTION_TYPE">.</field>
  <field type="uint8_t" name="info" display="bitmask">.</field>
  <field type="uint16_t[4]" name="failure_flags" enum="ESC_FAILURE_FLAGS">.</field>
  <field type="uint32_t[4]" name="error_count">.</field>
  <field type="int16_t[4]" name="temperature" units="cdegC" invalid="[INT16_MAX]">.</field>
</message>
<message id="291" name="ESC_STATUS"><description>.</description>
  <field type="uint8_t" name="index" instance="true">.</field>
  <field type="uint64_t" name="time_usec" units="us">.</field>
  <field type="int32_t[4]" name="rpm" units="rpm">.</field>
  <field type="float[4]" name="voltage" units="V">.</field>
  <field type="float[4]" name="current" units="A">.</field>
</message>
</messages></mavlink>
"""


@pytest.fixture
def ends():
    return mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None, 255, 190)


def parsed(msgs, ap, gcs):
    out = []
    for m in msgs:
        got = gcs.parse_buffer(m.pack(ap)) or []
        assert len(got) == 1 and got[0].get_type() == m.get_type()
        out.append(got[0])
    return out


def est():
    return Estimate(0.0, VehicleState((0.0, 0.0, 2.0, 0.0), (0.0,) * 4, (0.0,) * 4),
                    (0.0, 0.0, 0.0), 0.2, 0.01, True)


def escs(t, n=6):
    """Six ESCs heard at ``t`` except 2 (silent since t - 2 s) and 5 (never); 1 faulted."""
    out = []
    for i in range(n):
        seen = {2: t - 2.0, 5: None}.get(i, t)
        out.append(ThrusterReport(i, seen, faulted=i == 1, rpm=1000.4 * (i + 1) * (-1) ** i,
                                  voltage_v=16.0 - 0.1 * i, current_a=1.5 * i,
                                  temperature_c=None if i == 3 else 20.26 + i,
                                  error_count=i * 7))
    return out


def snap(t=12.5, **kw):
    return Snapshot(t, est(), Vehicle(), **kw)


def test_definitions_match_common_xml(tmp_path):
    xml = tmp_path / "esc.xml"
    xml.write_text(COMMON_XML)
    ours = {290: dialect.MAVLink_esc_info_message, 291: dialect.MAVLink_esc_status_message}
    for m in mavparse.MAVXML(str(xml), mavparse.PROTOCOL_2_0).message:
        cls = ours[m.id]
        assert (cls.msgname, cls.crc_extra) == (m.name, m.crc_extra)
        assert cls.fieldnames == m.fieldnames and cls.ordered_fieldnames == m.ordered_fieldnames
        assert cls.unpacker.size == m.wire_length
        assert mavlink.mavlink_map[m.id].crc_extra == m.crc_extra   # what the parser uses
    assert (tm.ESC_INFO, tm.ESC_STATUS) == (290, 291)
    assert all(mavlink.mavlink_map[i] is ours[i] for i in ours)   # this pymavlink has none


def test_esc_status_groups_of_four(ends):
    msgs = Telemetry(ends[0]).build_all(tm.ESC_STATUS, snap(escs=escs(12.5)))
    a, b = parsed(msgs, *ends)
    assert (a.index, b.index) == (0, 4) and a.time_usec == b.time_usec == 12_500_000
    assert a.rpm == [1000, -2001, 3001, -4002] and b.rpm == [5002, -6002, 0, 0]
    assert a.voltage == pytest.approx([16.0, 15.9, 15.8, 15.7])
    assert b.voltage == pytest.approx([15.6, 15.5, 0.0, 0.0])
    assert b.current == pytest.approx([6.0, 7.5, 0.0, 0.0])


def test_esc_info_fields(ends):
    tel = Telemetry(ends[0])
    s = snap(escs=escs(12.5), esc_bus="can")
    a, b = parsed(tel.build_all(tm.ESC_INFO, s), *ends)
    assert (a.index, a.count, b.index, b.count) == (0, 6, 4, 6)
    assert a.connection_type == b.connection_type == dialect.ESC_CONNECTION_TYPE_CAN
    assert a.info == 0b1011                      # ESC 2 silent
    assert b.info == 0b0001                      # ESC 5 never heard; 6, 7 do not exist
    assert a.failure_flags == [0, dialect.ESC_FAILURE_GENERIC, 0, 0] and b.failure_flags == [0] * 4
    assert a.error_count == [0, 7, 14, 21] and b.error_count == [28, 35, 0, 0]
    assert a.temperature == [2026, 2126, 2226, 32767]      # cdegC; ESC 3: not supplied
    assert b.temperature == [2426, 2526, 32767, 32767]
    assert (a.counter, b.counter) == (0, 1)
    c, _ = parsed(tel.build_all(tm.ESC_INFO, snap(13.5, escs=escs(13.5), esc_bus="serial")),
                  *ends)
    assert c.counter == 2 and c.connection_type == dialect.ESC_CONNECTION_TYPE_SERIAL


def test_esc_info_timeout_and_odd_values(ends):
    reports = [ThrusterReport(0, 10.0, rpm=math.nan, temperature_c=math.inf, error_count=-3),
               ThrusterReport(1, math.nan, rpm=1e12, temperature_c=-400.0)]
    tel = Telemetry(ends[0])
    info, = parsed(tel.build_all(tm.ESC_INFO, snap(10.9, escs=reports, esc_timeout_s=1.0)),
                   *ends)
    assert info.count == 2 and info.info == 0b01
    assert info.temperature == [32767, -32768, 32767, 32767] and info.error_count[0] == 0
    status, = parsed(tel.build_all(tm.ESC_STATUS, snap(10.9, escs=reports)), *ends)
    assert status.rpm[:2] == [0, 2 ** 31 - 1]
    late, = parsed(tel.build_all(tm.ESC_INFO, snap(11.5, escs=reports, esc_timeout_s=1.0)),
                   *ends)
    assert late.info == 0
    nan_time, = parsed(tel.build_all(tm.ESC_INFO, snap(math.nan, escs=reports)), *ends)
    assert nan_time.time_usec == 0 and nan_time.info == 0
    negative, = parsed(tel.build_all(tm.ESC_STATUS, snap(-1.0, escs=reports)), *ends)
    assert negative.time_usec == 0


def test_no_esc_messages_without_reports(ends):
    tel = Telemetry(ends[0])
    assert tel.build_all(tm.ESC_INFO, snap()) == [] and tel.build_all(tm.ESC_STATUS, snap()) == []
    assert tel.build_all(tm.ESC_INFO, snap(escs=[])) == []
    names = {m.get_type() for k in range(30) for m in tel.due(0.1 * k, snap(0.1 * k))}
    assert not names & {"ESC_INFO", "ESC_STATUS"}


def test_default_rates_and_group(ends):
    tel = Telemetry(ends[0])
    counts: dict[str, int] = {}
    for k in range(1000):                                  # 10 s at 100 Hz
        t = k * 0.01
        for m in tel.due(t, snap(t, escs=escs(t))):
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    assert abs(counts["ESC_STATUS"] - 2 * 100) <= 2        # two messages for six ESCs
    assert abs(counts["ESC_INFO"] - 2 * 10) <= 2
    tel.set_stream_rate(mavlink.MAV_DATA_STREAM_EXTRA3, 3)  # QGC's ArduSub request
    assert tel.interval_us(tm.ESC_STATUS) == tel.interval_us(tm.ESC_INFO) == 333333
    assert tel.set_interval(tm.ESC_STATUS, 50_000) and tel.interval_us(tm.ESC_STATUS) == 50_000
    tel.set_stream_rate(mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, 0)
    assert tel.interval_us(tm.ESC_STATUS) == 50_000


def test_request_message_builds_esc_info(ends):
    tel = Telemetry(ends[0])
    tel.due(0.0, snap(0.0, escs=escs(0.0)))
    tel.request(tm.ESC_INFO)
    out = [m.get_type() for m in tel.due(0.001, snap(0.001, escs=escs(0.0)))]
    assert out.count("ESC_INFO") == 2


def sys_status(ends, **kw):
    msg, = parsed(Telemetry(ends[0]).build_all(tm.SYS_STATUS, snap(**kw)), *ends)
    return msg


def test_sys_status_motor_outputs_health(ends):
    assert sys_status(ends).onboard_control_sensors_health & MOTORS
    assert sys_status(ends, esc_healthy=[True] * 6).onboard_control_sensors_health & MOTORS
    bad = sys_status(ends, esc_healthy=[True, True, False, True, True, True])
    assert not bad.onboard_control_sensors_health & MOTORS
    assert bad.onboard_control_sensors_present & MOTORS
    assert not sys_status(ends, motors_healthy=False).onboard_control_sensors_health & MOTORS


def test_quiet_ticks_send_what_due_sends_and_defer_their_snapshot(ends):
    """``quiet`` is ``due``'s "nothing now" without the tick's snapshot: 5 s at 200 Hz (a rate
    change and a one-shot request on the way) send the same messages as ``due`` on every tick,
    and a quiet tick's snapshot is built once, when something reads it."""
    lazy, eager = Telemetry(ends[0]), Telemetry(mavlink.MAVLink(None, 1, 1))
    built: list[float] = []
    sent_lazy: list[str] = []
    sent_eager: list[str] = []
    for k in range(1000):
        t = k * 0.005
        if k == 300:
            for tel in (lazy, eager):
                tel.set_stream_rate(mavlink.MAV_DATA_STREAM_EXTRA1, 25)
        if k == 600:
            for tel in (lazy, eager):
                tel.request(tm.ESC_INFO)

        def make(t=t):
            built.append(t)
            return snap(t, escs=escs(t))

        if not lazy.quiet(t, make):
            sent_lazy += [m.get_type() for m in lazy.due(t, make())]
        sent_eager += [m.get_type() for m in eager.due(t, snap(t, escs=escs(t)))]
    assert sent_lazy == sent_eager and "ESC_INFO" in sent_eager and len(sent_eager) > 100
    assert len(built) < 500                                  # most ticks are quiet
    tel = Telemetry(ends[0])
    tel.due(0.0, snap(0.0))
    calls: list[float] = []
    assert tel.quiet(0.001, lambda: calls.append(0.001) or snap(0.001))
    assert calls == [] and tel.last_snapshot.time_s == 0.001 and calls == [0.001]
    assert tel.last_snapshot.time_s == 0.001 and calls == [0.001]     # built once
