"""MAV_CMD_DO_MOTOR_TEST as ArduSub answers it (ArduSub/motors.cpp, autopilot/core/motor_test.py):
a real vehicle core behind its surface and real MAVLink 2 frames (tests/gcs_rig.py), the
setpoint the runtime sends through its output; then the real runtime's HIL output."""
from __future__ import annotations

import pytest

from autopilot.core.motor_test import COOLDOWN_S, KEEPALIVE_S, MotorTest, pwm_to_command
from autopilot.protocol.mavlink_dialect import mavlink as C
from gcs_rig import Rig, estimate

TEST = C.MAV_CMD_DO_MOTOR_TEST
PWM, PERCENT, PILOT = C.MOTOR_TEST_THROTTLE_PWM, C.MOTOR_TEST_THROTTLE_PERCENT, \
    C.MOTOR_TEST_THROTTLE_PILOT
BOARD = C.MOTOR_TEST_ORDER_BOARD
ACCEPTED, FAILED = C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_FAILED


def results(out) -> list:
    return [m.result for m in out if m.get_type() == "COMMAND_ACK" and m.command == TEST]


def texts(out) -> list:
    return [(m.text, m.severity) for m in out if m.get_type() == "STATUSTEXT"]


def motor_test(rig: Rig, motor, pwm, kind=PWM, order=BOARD, confirmation=0) -> list:
    s = rig.gcs
    return rig.send(s, s.mav.command_long_encode(1, 1, TEST, confirmation, motor, kind, pwm,
                                                 2.0, 0, order, 0))


def setpoint(rig: Rig):
    """One tick 5 ms on; its events kept in ``rig.events``."""
    rig.t += 0.005
    step = rig.core.step(rig.t, estimate(rig.t), None, rig.surface.ground_input(rig.t))
    rig.events = getattr(rig, "events", []) + step.events
    return step.setpoint


@pytest.fixture
def armed():
    rig = Rig()
    rig.step(n=5)
    rig.command(rig.gcs, C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert rig.core.vehicle.armed
    return rig


def test_refused_while_disarmed_as_ardusub():
    rig = Rig()
    rig.step(n=5)
    out = motor_test(rig, 0, 1700)
    assert results(out) == [FAILED]
    assert texts(out) == [("Arm motors before testing motors.", 4),
                          ("motor test initialization failed!", 4)]
    assert setpoint(rig).motor_test is None


@pytest.mark.parametrize("motor", range(6))
def test_each_thruster_alone_at_the_command(armed, motor):
    assert results(motor_test(armed, motor, 1700)) == [ACCEPTED]
    sp = setpoint(armed)
    want = [0.0] * 6
    want[motor] = 0.5
    assert sp.motor_test == pytest.approx(want)
    assert not sp.thrust_allowed                          # the controller's tau is not flown
    assert sp.output_commands((0.3,) * 6) == pytest.approx(want)   # MOT_n_DIRECTION bypassed


def test_percent_maps_onto_1100_1900(armed):
    motor_test(armed, 1, 75, kind=PERCENT)
    assert setpoint(armed).motor_test[1] == pytest.approx(0.5)
    motor_test(armed, 1, 150, kind=PERCENT)               # constrained to 100 %
    assert setpoint(armed).motor_test[1] == pytest.approx(1.0)
    motor_test(armed, 1, 0, kind=PERCENT)
    assert setpoint(armed).motor_test[1] == pytest.approx(-1.0)


def test_bad_requests_fail_with_ardusubs_texts(armed):
    out = motor_test(armed, 0, 1700, order=0)
    assert results(out) == [FAILED] and texts(out) == [("bad test type 0.00", 4)]
    out = motor_test(armed, 0, 1700, kind=PILOT)
    assert results(out) == [FAILED] and texts(out) == [("bad throttle type 2.00", 4)]
    assert results(motor_test(armed, 6, 1700)) == [FAILED]        # channels 0-5 only
    assert results(motor_test(armed, 0, 1700, kind=7)) == [FAILED]
    assert results(motor_test(armed, float("inf"), 1700)) == [C.MAV_RESULT_DENIED]


def test_a_second_command_replaces_the_first_and_others_stay(armed):
    motor_test(armed, 2, 1700)
    motor_test(armed, 2, 1300)                            # the same motor: replaced
    assert setpoint(armed).motor_test == pytest.approx([0, 0, -0.5, 0, 0, 0])
    motor_test(armed, 4, 1900)                            # another: output_test_num leaves 2
    assert setpoint(armed).motor_test == pytest.approx([0, 0, -0.5, 0, 1.0, 0])
    motor_test(armed, 2, 1500)
    assert setpoint(armed).motor_test == pytest.approx([0, 0, 0, 0, 1.0, 0])


def test_keep_alive_timeout_disarms_and_cools_down(armed):
    for _ in range(20):                                   # 2 s of a 10 Hz stream: running
        motor_test(armed, 3, 1650)
        last = armed.t
        armed.t += 0.1
        assert setpoint(armed).motor_test[3] == pytest.approx(0.375)
    while setpoint(armed).motor_test is not None:
        assert armed.t - last <= KEEPALIVE_S + 0.01
    assert armed.t - last == pytest.approx(KEEPALIVE_S, abs=0.006)
    assert not armed.core.vehicle.armed
    assert [(e.text, e.severity) for e in armed.events] == [("Motor test timed out!", 6)]
    armed.command(armed.gcs, C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    out = motor_test(armed, 3, 1650)
    assert results(out) == [FAILED]
    assert texts(out)[0] == ("10 second cooldown required after motor test", 2)
    armed.t += COOLDOWN_S
    assert results(motor_test(armed, 3, 1650)) == [ACCEPTED]


def test_every_test_is_bounded_even_if_asked_for_long():
    mt = MotorTest(6)
    assert mt.request(0.0, True, 0, PWM, 1900, BOARD) == (True, [])
    assert mt.tick(KEEPALIVE_S, True) == []
    assert [t.text for t in mt.tick(KEEPALIVE_S + 0.001, True)] == ["Motor test timed out!"]
    assert mt.commands is None


def test_disarming_ends_the_test(armed):
    motor_test(armed, 0, 1700)
    armed.command(armed.gcs, C.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert setpoint(armed).motor_test is None


def test_a_retransmission_still_keeps_it_alive(armed):
    for confirmation in range(5):
        assert results(motor_test(armed, 0, 1700, confirmation=confirmation)) == [ACCEPTED]
        armed.t += 0.3
        assert setpoint(armed).motor_test is not None


def test_command_int_takes_the_order_from_y(armed):
    s = armed.gcs
    out = armed.send(s, s.mav.command_int_encode(1, 1, 0, TEST, 0, 0, 5, PWM, 1100, 1, 0,
                                                 BOARD, 0))
    assert results(out) == [ACCEPTED]
    assert setpoint(armed).motor_test[5] == pytest.approx(-1.0)


def test_pwm_to_command():
    assert [pwm_to_command(p) for p in (1100, 1300, 1500, 1900, 2100, 900)] == \
        [-1.0, -0.5, 0.0, 1.0, 1.0, -1.0]
