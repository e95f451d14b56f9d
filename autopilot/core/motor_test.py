"""MAV_CMD_DO_MOTOR_TEST as ArduSub answers it (ArduSub/motors.cpp ``handle_do_motor_test``,
``init_motor_test``, ``verify_motor_test``; AP_MotorsMatrix ``output_test_num``), for
QGroundControl's Sub Motors page (it arms the vehicle, then streams the command). A pure state
machine: requests and ticks come in with the time, the per-thruster commands come out; the core
puts them in its Setpoint and the runtime sends them through the normal output driver.

- The vehicle must be armed: "Arm motors before testing motors." (WARNING), then "motor test
  initialization failed!" (WARNING), FAILED. A test that timed out leaves a 10 s cool-down
  ("10 second cooldown required after motor test", CRITICAL, FAILED).
- param1: the motor as its output channel, 0-based (``output_test_num`` indexes the channel
  with it: ArduSub does not subtract 1); a channel beyond the frame's thrusters is FAILED.
- param2 throttle type: MOTOR_TEST_THROTTLE_PWM (1) the PWM itself; _PERCENT (0) 0-100 %
  onto the throttle channel's 1100-1900 (RC3_MIN / RC3_MAX); _PILOT (2): "bad throttle type",
  FAILED; any other: FAILED. PWM 1500 is neutral, 1100 / 1900 full reverse / forward: the
  thruster command is (pwm - 1500) / 400, clamped to [-1, 1].
- param6 test order must be MOTOR_TEST_ORDER_BOARD (2): else "bad test type", FAILED.
- param4 (timeout) and param5 (motor count) are ignored, as ArduSub ignores them: the test
  lives as long as the commands keep coming at 2 Hz or more. 0.5 s without one: "Motor test
  timed out!" (INFO), the vehicle disarms, the cool-down starts. That keep-alive is the
  bound on every test: a thruster never runs longer than 0.5 s past the last command.
- While the test runs the mixer is bypassed: every thruster is at neutral except those a
  command set (each command sets its channel and leaves the others as they were), and
  MOT_n_DIRECTION is not applied (ArduSub writes the PWM to the channel). Disarming ends it.

Time is the ground station's (wall) clock: the keep-alive is a property of the link.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

THROTTLE_PERCENT, THROTTLE_PWM, THROTTLE_PILOT = 0, 1, 2      # MOTOR_TEST_THROTTLE_TYPE
ORDER_BOARD = 2                                              # MOTOR_TEST_ORDER_BOARD
KEEPALIVE_S = 0.5
COOLDOWN_S = 10.0
PWM_MIN, PWM_MAX, PWM_NEUTRAL, PWM_HALF_RANGE = 1100.0, 1900.0, 1500.0, 400.0
SEVERITY_CRITICAL, SEVERITY_WARNING, SEVERITY_INFO = 2, 4, 6


@dataclass(frozen=True)
class TestText:
    text: str
    severity: int


def pwm_to_command(pwm: float) -> float:
    return max(-1.0, min(1.0, (pwm - PWM_NEUTRAL) / PWM_HALF_RANGE))


class MotorTest:
    def __init__(self, n_thrusters: int) -> None:
        self.n = n_thrusters
        self.active = False
        self.last_s: float | None = None       # last DO_MOTOR_TEST taken
        self.failed_s: float | None = None     # last timeout (the cool-down)
        self._commands = [0.0] * n_thrusters

    @property
    def commands(self) -> tuple[float, ...] | None:
        """The thruster commands while a test runs, else None."""
        return tuple(self._commands) if self.active else None

    def request(self, now_s: float, armed: bool, motor, throttle_type, throttle,
                order) -> tuple[bool, list[TestText]]:
        """One DO_MOTOR_TEST: (accepted, texts)."""
        self.last_s = now_s
        if not self.active:
            texts = self._start(now_s, armed)
            if texts:
                return False, texts + [TestText("motor test initialization failed!",
                                                SEVERITY_WARNING)]
        if not _finite(motor, throttle_type, throttle, order):
            return False, []
        if float(order) != ORDER_BOARD:
            return False, [TestText(f"bad test type {float(order):0.2f}", SEVERITY_WARNING)]
        kind = float(throttle_type)
        if kind == THROTTLE_PILOT:
            return False, [TestText(f"bad throttle type {kind:0.2f}", SEVERITY_WARNING)]
        if kind == THROTTLE_PWM:
            pwm = float(throttle)
        elif kind == THROTTLE_PERCENT:
            pct = min(max(float(throttle), 0.0), 100.0)
            pwm = PWM_MIN + pct * 0.01 * (PWM_MAX - PWM_MIN)
        else:
            return False, []
        channel = int(float(motor))              # uint8_t in ArduSub: the fraction goes
        if not 0 <= channel < self.n:
            return False, []
        self._commands[channel] = pwm_to_command(pwm)
        return True, []

    def _start(self, now_s: float, armed: bool) -> list[TestText]:
        if self.failed_s is not None and now_s < self.failed_s + COOLDOWN_S:
            return [TestText("10 second cooldown required after motor test", SEVERITY_CRITICAL)]
        if not armed:
            return [TestText("Arm motors before testing motors.", SEVERITY_WARNING)]
        self._commands = [0.0] * self.n          # enable_motor_output: all at neutral
        self.active = True
        return []

    def tick(self, now_s: float | None, armed: bool) -> list[TestText]:
        """Each control tick: a test ends when the vehicle disarms, and times out (the caller
        then disarms) 0.5 s after the last command."""
        if not self.active:
            return []
        if not armed:
            self.active = False
            return []
        if now_s is not None and self.last_s is not None and now_s > self.last_s + KEEPALIVE_S:
            self.active = False
            self.failed_s = now_s
            return [TestText("Motor test timed out!", SEVERITY_INFO)]
        return []


def _finite(*values) -> bool:
    try:
        return all(math.isfinite(float(v)) for v in values)
    except (TypeError, ValueError):
        return False
