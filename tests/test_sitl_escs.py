"""Simulated DroneCAN ESCs against the autopilot's CanOutput on python-can's 'virtual' bus, and
the simulated battery."""
from __future__ import annotations


import can
import pytest

from autopilot.protocol import dronecan_codec as codec
from autopilot.outputs.can import CanOutput
from config.loader import ConfigError, Section
from sitl.battery import Battery, BatteryConfig, thruster_current_a
from sitl.esc_nodes import EscBus, Periodic, SimEsc

STEP_S = 0.005                  # the 200 Hz control rate of the realistic configuration
LSB = 1.0 / codec.RAW_COMMAND_MAX


def run(out: CanOutput, escs: EscBus, t0: float, t1: float, commands, rpm=None, current=None,
        voltage=15.8) -> float:
    """Lockstep at 200 Hz over [t0, t1): command, ESCs take it, ESCs report, autopilot polls."""
    n = len(escs.esc_indices)
    rpm = rpm if rpm is not None else [1000.0] * n
    current = current if current is not None else [2.0] * n
    k = 0
    while (t := t0 + k * STEP_S) < t1 - 1e-9:
        out.send(t, commands, armed=True)
        escs.service(t)
        escs.publish_status(t, rpm, current, voltage)
        out.poll(t)
        k += 1
    return t


# -- commands -----------------------------------------------------------------------------------

def test_raw_command_reaches_the_mapped_esc_with_direction_and_scale(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=[2, 0, 1], direction=[1, -1, 1], scale=[1.0, 0.5, 1.0])
    escs = EscBus(b, esc_indices=[0, 1, 2])
    out.send(0.0, [0.5, 0.8, -0.3], armed=True)      # also sends the autopilot's NodeStatus
    assert escs.service(0.0) == 1 and escs.commands_received == 1
    assert escs.outputs(0.0) == pytest.approx([-0.4, -0.3, 0.5], abs=LSB)
    assert [escs.escs[k].node_id for k in (0, 1, 2)] == [20, 21, 22]
    out.send(0.01, [0.5, 0.8, -0.3], armed=False)
    assert escs.service(0.01) == 1
    assert escs.outputs(0.01) == [0.0, 0.0, 0.0]


def test_six_escs_multi_frame_all_get_their_values(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=range(6))
    escs = EscBus(b, esc_indices=range(6))
    cmd = [0.1, -0.2, 0.3, -0.4, 0.5, -1.0]
    out.send(0.0, cmd, armed=True)
    assert escs.service(0.0) == 1
    assert escs.outputs(0.0) == pytest.approx(cmd, abs=LSB)
    assert escs.reassembler.stats.dropped == 0


def test_esc_beyond_the_command_array_gets_no_command(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=[0, 1])
    escs = EscBus(b, esc_indices=[0, 1, 5])
    out.send(0.0, [0.5, 0.5], armed=True)
    assert escs.service(0.0) == 1
    assert escs.outputs(0.0) == pytest.approx([0.5, 0.5, 0.0], abs=LSB)
    assert escs.outputs(1.0)[2] == 0.0 and escs.escs[5].watchdog_trips == 0   # never commanded


def test_commands_from_another_node_are_ignored(buses):
    a, b = buses
    escs = EscBus(b, esc_indices=[0], autopilot_node_id=10)
    for msg in codec.encode_raw_command([0.7], node_id=11, transfer_id=0):
        a.send(msg)
    assert escs.service(0.0) == 0 and escs.outputs(0.0) == [0.0]


def test_last_command_tid_follows_the_transfer_ids_through_the_wrap(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=range(6))
    escs = EscBus(b, esc_indices=range(6))
    assert escs.last_command_tid is None
    for k in range(40):
        tid = out.raw_tid
        out.send(k * STEP_S, [0.01 * k] * 6, armed=True)
        assert escs.service(k * STEP_S) == 1
        assert escs.last_command_tid == tid == k % 32
    assert escs.commands_received == 40


# -- watchdog ------------------------------------------------------------------------------------

def test_watchdog_zeroes_after_250ms_counts_one_trip_and_recovers(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=[0])
    escs = EscBus(b, esc_indices=[0])
    esc = escs.escs[0]
    out.send(0.0, [0.6], armed=True)
    escs.service(0.0)
    assert escs.outputs(0.25) == pytest.approx([0.6], abs=LSB)     # 250 ms old: still held
    assert escs.outputs(0.26) == [0.0] and esc.watchdog_trips == 1
    assert escs.outputs(0.5) == [0.0] and esc.watchdog_trips == 1  # one trip per silence
    out.send(0.6, [-0.3], armed=True)
    escs.service(0.6)
    assert escs.outputs(0.6) == pytest.approx([-0.3], abs=LSB)
    assert escs.outputs(0.9) == [0.0] and esc.watchdog_trips == 2


def test_sim_esc_scales_clips_and_fails():
    esc = SimEsc(esc_index=3, node_id=23)
    assert esc.output(0.0) == 0.0                                   # never commanded
    esc.on_raw(8191, 0.0)
    assert esc.output(0.0) == 1.0
    esc.on_raw(-9000, 0.0)
    assert esc.output(0.0) == -1.0
    esc.fail("fault")
    assert esc.output(0.0) == 0.0
    assert [esc.next_error_count() for _ in range(3)] == [1, 2, 3]
    esc.fail(None)
    assert esc.output(0.0) == -1.0 and esc.next_error_count() == 3
    esc.fail("silent")
    esc.on_raw(4096, 0.1)                                           # a dead node is deaf
    assert esc.output(0.1) == 0.0 and esc.commands_taken == 2
    with pytest.raises(ValueError):
        esc.fail("smoke")


# -- telemetry -----------------------------------------------------------------------------------

def test_status_at_10hz_reaches_the_autopilot_table(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=range(6), direction=[1, -1, 1, 1, 1, 1])
    escs = EscBus(b, esc_indices=range(6))
    rpm = [1200.0, 1200.0, -800.0, 0.0, 500.0, 900.0]
    current = [3.0, 3.0, 1.5, 0.1, 1.0, 2.0]
    cmd = [0.5, 0.5, -0.3, 0.0, 0.2, 0.4]
    run(out, escs, 0.0, 1.0, cmd, rpm, current, voltage=15.8)
    assert set(out.escs) == set(range(6))
    assert [out.escs[k].messages for k in range(6)] == [10] * 6     # 0.0, 0.1, ..., 0.9
    st = out.escs[0]
    assert st.source_node_id == 20 and st.rpm == 1200
    assert st.voltage == pytest.approx(15.8, rel=1e-3)              # float16 on the wire
    assert st.current == pytest.approx(3.0, rel=1e-3)
    assert st.temperature_k == pytest.approx(293.15, rel=1e-3)
    assert out.escs[1].rpm == -1200                                 # reversed ESC: reverse rpm
    assert out.escs[2].rpm == -800 and out.escs[3].rpm == 0
    assert out.silent_escs(1.0) == [] and out.faulted_escs() == []
    assert {n: out.nodes[n].health for n in range(20, 26)} == {n: codec.HEALTH_OK
                                                               for n in range(20, 26)}
    assert escs.tx_errors == 0


def test_silent_esc_stops_its_status_and_ignores_commands(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=range(4))
    escs = EscBus(b, esc_indices=range(4))
    t = run(out, escs, 0.0, 0.5, [0.4] * 4)
    escs.fail(1, "silent")
    seen = out.escs[1].messages
    t = run(out, escs, t + STEP_S, 1.2, [0.4] * 4)
    assert out.escs[1].messages == seen
    assert out.silent_escs(t, timeout_s=0.5) == [1]
    assert escs.outputs(t) == pytest.approx([0.4, 0.0, 0.4, 0.4], abs=LSB)
    escs.fail(1, None)                             # it reboots: Status again, uptime from 0
    t = run(out, escs, t + STEP_S, t + 0.2, [0.4] * 4)
    assert out.escs[1].messages == seen + 2 and out.nodes[21].uptime_s == 0
    assert out.silent_escs(t) == [] and escs.outputs(t)[1] == pytest.approx(0.4, abs=LSB)


def test_fault_esc_error_count_rises_and_recovers_its_drive(buses):
    a, b = buses
    out = CanOutput(a, node_id=10, esc_map=range(4))
    escs = EscBus(b, esc_indices=range(4))
    t = run(out, escs, 0.0, 0.3, [0.4] * 4)
    assert out.faulted_escs() == []
    escs.fail(0, "fault")
    t = run(out, escs, t + STEP_S, 1.5, [0.4] * 4)
    assert out.faulted_escs() == [0]
    assert out.escs[0].error_count - out.escs[0].first_error_count >= 10
    assert out.nodes[20].health == codec.HEALTH_WARNING and out.nodes[21].health == codec.HEALTH_OK
    assert escs.outputs(t)[0] == 0.0 and out.silent_escs(t) == []
    escs.fail(0, None)
    assert escs.outputs(t)[0] == pytest.approx(0.4, abs=LSB)


def test_corrupted_multi_frame_transfer_is_rejected_by_crc(buses):
    a, b = buses
    escs = EscBus(b, esc_indices=range(8))
    frames = codec.encode_raw_command([0.9] * 8, node_id=10, transfer_id=5)
    assert len(frames) == 3                        # 8 x 14 bits + the 2-byte transfer CRC
    middle = frames[1]
    data = bytearray(middle.data)
    data[0] ^= 0x10
    frames[1] = can.Message(arbitration_id=middle.arbitration_id, data=data, is_extended_id=True)
    for msg in frames:
        a.send(msg)
    assert escs.service(0.0) == 0
    assert escs.reassembler.stats.crc_errors == 1
    assert escs.outputs(0.0) == [0.0] * 8 and escs.last_command_tid is None
    for msg in codec.encode_raw_command([0.9] * 8, node_id=10, transfer_id=6):
        a.send(msg)
    assert escs.service(0.01) == 1 and escs.last_command_tid == 6
    assert escs.outputs(0.01) == pytest.approx([0.9] * 8, abs=LSB)


def test_send_errors_are_counted_not_raised(buses):
    a, b = buses
    escs = EscBus(b, esc_indices=[0])
    b.shutdown()                                   # sending on a shut bus raises CanError
    assert escs.publish_status(0.0, [0.0], [0.0], 16.0) == 2
    assert escs.tx_errors == 2 and escs.tx_frames == 0


def test_periodic_keeps_phase_and_restarts_after_a_jump():
    p = Periodic(0.1)
    ticks = [k * STEP_S for k in range(100)]
    assert [t for t in ticks if p.due(t)] == pytest.approx([0.1 * k for k in range(5)])
    assert p.due(3.0) and not p.due(3.05) and p.due(3.1)             # a jump forward
    assert p.due(1.0) and not p.due(1.05)                            # the clock went back


def test_a_delayed_periodic_keeps_its_phase():
    p = Periodic(0.1, delay_s=0.05)
    ticks = [k * STEP_S for k in range(100)]
    assert [t for t in ticks if p.due(t)] == pytest.approx([0.05 + 0.1 * k for k in range(5)])
    with pytest.raises(ValueError):
        Periodic(0.1, delay_s=0.1)


def test_the_escs_status_is_spread_over_its_period(buses):
    """Six ESCs at 10 Hz: one Status a 1/60 s, never six in one tick; each ESC every 0.1 s."""
    _, b = buses
    escs = EscBus(b, esc_indices=range(6))
    sent = {}
    for k in range(200):                           # 1 s at 200 Hz
        t = k * STEP_S
        before = escs.tx_frames
        escs.publish_status(t, [1000.0] * 6, [2.0] * 6, 16.0)
        sent[k] = escs.tx_frames - before
    status_frames = 3                              # esc.Status: a three-frame transfer
    busiest = max(n for k, n in sent.items() if k > 0)
    assert busiest <= status_frames + 1            # one Status, maybe one NodeStatus
    assert sum(sent.values()) == 6 * 10 * status_frames + 6     # and the six 1 Hz NodeStatus


# -- battery -------------------------------------------------------------------------------------

def test_battery_sags_under_load_and_with_discharge():
    battery = Battery(BatteryConfig())
    assert battery.soc == 1.0 and battery.voltage_v == pytest.approx(16.8)
    battery.step(60.0, 0.001)
    assert battery.current_a == 60.0
    assert battery.voltage_v == pytest.approx(battery.open_circuit_v - 60.0 * 0.03)
    under_load = battery.voltage_v
    battery.step(0.0, 0.001)
    assert battery.voltage_v > under_load                           # the sag recovers at rest
    for _ in range(900):                                            # 9 Ah out of 18
        battery.step(18.0, 2.0)
    assert battery.soc == pytest.approx(0.5, abs=1e-3)
    assert battery.open_circuit_v == pytest.approx(4 * 3.75, abs=0.01)
    for _ in range(2000):
        battery.step(18.0, 2.0)
    assert battery.soc == 0.0 and battery.open_circuit_v == pytest.approx(13.2)
    battery.step(-5.0, 1.0)                                         # charging: above open circuit
    assert battery.soc > 0.0 and battery.voltage_v > battery.open_circuit_v


def test_thruster_current_model():
    assert thruster_current_a(0.0, 50.0, 40.0, 16.0) == pytest.approx(0.1)
    assert thruster_current_a(50.0, 50.0, 40.0, 16.0) == pytest.approx(24.0)
    assert thruster_current_a(-40.0, 50.0, 40.0, 16.0) == pytest.approx(24.0)   # reverse limit
    half = thruster_current_a(25.0, 50.0, 40.0, 16.0)
    assert half == pytest.approx(0.1 + 23.9 * 0.5 ** 1.5)
    assert thruster_current_a(25.0, 50.0, 40.0, 14.0) > half        # same thrust, lower voltage


def test_battery_config_from_section():
    assert BatteryConfig.from_section(Section({}, "b.yaml")) == BatteryConfig()
    c = BatteryConfig.from_section(Section({"cells": 6, "capacity_ah": 10, "soc0": 0.5}, "b.yaml"))
    assert (c.cells, c.capacity_ah, c.soc0) == (6, 10.0, 0.5)
    assert Battery(c).open_circuit_v == pytest.approx(6 * 3.75)


@pytest.mark.parametrize("data, key", [
    ({"cells": 0}, "cells"), ({"cells": 2.5}, "cells"), ({"capacity_ah": 0}, "capacity_ah"),
    ({"internal_ohm": -0.1}, "internal_ohm"), ({"soc0": 1.5}, "soc0"),
    ({"v_full_per_cell": "x"}, "v_full_per_cell"),
    ({"v_empty_per_cell": 4.3}, "v_empty_per_cell"),
])
def test_battery_config_errors_name_the_key(data, key):
    with pytest.raises(ConfigError, match=f"'battery.{key}'"):
        BatteryConfig.from_section(Section(data, "b.yaml", "battery."))
