"""The gamepad as ArduSub pilots fly it: MANUAL_CONTROL buttons through BTNn_FUNCTION /
BTNn_SFUNCTION (ArduSub's default table), the shift button, the pilot gain (JS_GAIN_*, its
NAMED_VALUE_FLOAT and STATUSTEXT), sticks scaled by the gain, edges, the input hold. A real
vehicle core behind its surface, real MAVLink 2 frames (tests/gcs_rig.py)."""
from __future__ import annotations

import pytest

from autopilot.core.joystick import (DEFAULT_BUTTONS, Joystick, JoystickSettings, SetMode,
                                     initial_gain)
from autopilot.messages import Mode
from autopilot.protocol.mavlink_dialect import mavlink as C
from gcs_rig import Rig

CUSTOM = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
# ArduSub's default buttons (joystick.cpp default_js_buttons)
B_MANUAL, B_DEPTH_HOLD, B_STABILIZE, B_DISARM, B_SHIFT, B_ARM = 1, 2, 3, 4, 5, 6
B_INPUT_HOLD, B_GAIN_INC, B_GAIN_DEC = 8, 11, 12


def bit(*buttons: int) -> int:
    return sum(1 << b for b in buttons)


def sticks(rig: Rig, buttons: int = 0, x=0, y=0, z=500, r=0, buttons2: int = 0) -> list:
    s = rig.gcs
    return rig.send(s, s.mav.manual_control_encode(1, x, y, z, r, buttons, buttons2))


def press(rig: Rig, *buttons: int) -> list:
    """Press and release: two messages, as a gamepad streams them."""
    out = sticks(rig, bit(*buttons))
    return out + sticks(rig, 0)


def texts(out) -> list:
    return [(m.text, m.severity) for m in out if m.get_type() == "STATUSTEXT"]


def gains(out) -> list:
    return [round(m.value, 6) for m in out
            if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "PilotGain"]


def set_param(rig: Rig, name: str, value) -> None:
    s = rig.gcs
    out = rig.send(s, s.mav.param_set_encode(1, 1, name.encode(), value,
                                             C.MAV_PARAM_TYPE_INT32))
    assert [m.param_value for m in out if m.get_type() == "PARAM_VALUE"] == [value]


@pytest.fixture
def rig():
    r = Rig()
    r.step(n=5)
    return r


# ------------------------------------------------------------------------ the default table
def test_default_table_is_ardusubs():
    assert DEFAULT_BUTTONS[:16] == (
        (0, 0), (5, 0), (7, 0), (6, 0), (4, 0), (1, 0), (3, 0), (21, 0),
        (48, 0), (23, 27), (22, 26), (42, 47), (43, 46), (33, 45), (32, 44), (0, 0))
    assert DEFAULT_BUTTONS[16:] == ((0, 0),) * 16


def test_parameters_hold_the_table(rig):
    get = rig.core.params.get
    assert [(get(f"BTN{i}_FUNCTION"), get(f"BTN{i}_SFUNCTION")) for i in range(32)] == \
        [tuple(map(float, f)) for f in DEFAULT_BUTTONS]
    assert (get("JS_GAIN_DEFAULT"), get("JS_GAIN_MIN"), get("JS_GAIN_MAX"),
            get("JS_GAIN_STEPS"), get("JS_THR_GAIN")) == (0.5, 0.25, 1.0, 4, 1.0)
    s = rig.gcs
    out = rig.send(s, s.mav.param_set_encode(1, 1, b"BTN3_FUNCTION", 14, C.MAV_PARAM_TYPE_INT32))
    assert [m.param_value for m in out if m.get_type() == "PARAM_VALUE"] == [6.0]   # refused


# ------------------------------------------------------------------------ arming
def test_arm_and_disarm_by_button(rig):
    press(rig, B_ARM)
    assert rig.core.vehicle.armed
    press(rig, B_DISARM)
    assert not rig.core.vehicle.armed


def test_a_refused_arm_says_what_command_long_says():
    rig = Rig()                                  # no tick yet: no estimate
    by_button = texts(press(rig, B_ARM))
    by_command = texts(rig.command(rig.gcs, C.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    assert by_button == by_command == [("Arm: Waiting for state estimate", 2)]
    assert not rig.core.vehicle.armed


def test_arm_toggle_held_acts_once(rig):
    set_param(rig, "BTN0_FUNCTION", 2)           # k_arm_toggle
    for _ in range(5):
        sticks(rig, bit(0))
    assert rig.core.vehicle.armed
    sticks(rig, 0)
    press(rig, 0)
    assert not rig.core.vehicle.armed


# ------------------------------------------------------------------------ modes
def test_mode_buttons(rig):
    for button, mode in ((B_DEPTH_HOLD, Mode.ALT_HOLD), (B_STABILIZE, Mode.STABILIZE),
                         (B_MANUAL, Mode.MANUAL)):
        press(rig, button)
        assert rig.core.vehicle.mode == mode
    set_param(rig, "BTN15_FUNCTION", 8)          # k_mode_poshold
    press(rig, 15)
    assert rig.core.vehicle.mode == Mode.POSHOLD


def test_a_refused_mode_says_what_set_mode_says(rig):
    set_param(rig, "BTN0_FUNCTION", 9)           # k_mode_auto, no mission
    by_button = texts(press(rig, 0))
    s = rig.gcs
    by_set_mode = texts(rig.send(s, s.mav.set_mode_encode(1, CUSTOM, Mode.AUTO)))
    assert by_button == by_set_mode == [("Mode change to AUTO failed: no mission", 4)]
    assert rig.core.vehicle.mode == Mode.MANUAL
    set_param(rig, "BTN0_FUNCTION", 12)          # k_mode_acro: ArduSub's, not flown here
    assert texts(press(rig, 0)) == [("Mode 1 not available", 4)]


# ------------------------------------------------------------------------ the gain
def test_gain_steps_with_its_named_value_and_text(rig):
    first = sticks(rig)
    assert gains(first) == [0.5]                 # reported at the first MANUAL_CONTROL
    out = press(rig, B_GAIN_INC)
    assert gains(out) == [0.75] and texts(out) == [("#Gain is 75%", 6)]
    assert texts(press(rig, B_GAIN_INC)) == [("#Gain is 100%", 6)]
    assert texts(press(rig, B_GAIN_INC)) == [("#Gain is 100%", 6)]      # JS_GAIN_MAX
    for want in (75, 50, 25, 25):                                       # JS_GAIN_MIN
        assert texts(press(rig, B_GAIN_DEC)) == [(f"#Gain is {want}%", 6)]
    assert rig.core.joystick.gain == pytest.approx(0.25)


def test_gain_toggle_and_one_step(rig):
    set_param(rig, "BTN0_FUNCTION", 41)          # k_gain_toggle
    assert texts(press(rig, 0)) == [("#Gain: 50%", 6)]
    assert texts(press(rig, 0)) == [("#Gain: 100%", 6)]
    set_param(rig, "JS_GAIN_STEPS", 1)           # always JS_GAIN_DEFAULT
    assert texts(press(rig, B_GAIN_INC)) == [("#Gain is 50%", 6)]


def test_initial_gain_as_init_joystick():
    assert initial_gain(JoystickSettings()) == 0.5
    # JS_GAIN_DEFAULT outside [min, max]: the step below the middle, min + (4 // 2 - 1) * 0.25
    s = JoystickSettings(gain_default=0.2, gain_min=0.25, gain_max=1.0, gain_steps=4)
    assert initial_gain(s) == pytest.approx(0.5)


def test_sticks_scaled_by_the_gain(rig):
    sticks(rig, x=1000, y=-500, z=1000, r=200)
    p = rig.surface.pilot
    assert (p.x, p.y, p.z, p.r) == pytest.approx((0.5, -0.25, -0.5, 0.1))   # z up: -down
    press(rig, B_GAIN_INC)
    sticks(rig, x=1000, z=0)
    p = rig.surface.pilot
    assert (p.x, p.z) == pytest.approx((0.75, 0.75))
    set_param(rig, "JS_THR_GAIN", 2)
    sticks(rig, z=750)
    assert rig.surface.pilot.z == pytest.approx(-0.75)     # 0.5 stick x 0.75 x 2
    sticks(rig, z=1000)
    assert rig.surface.pilot.z == -1.0                     # 1900 PWM at most


def test_manual_mode_flies_the_scaled_sticks(rig):
    press(rig, B_ARM)
    sticks(rig, x=1000)
    core = rig.core
    step = core.step(rig.t, core.pipeline.estimate or _estimate(rig.t), None,
                     rig.surface.ground_input(rig.t))
    tau_max = core.guidance.s.tau_max
    assert step.setpoint.guidance.pilot_tau[0] == pytest.approx(0.5 * tau_max[0])


def _estimate(t):
    from gcs_rig import estimate
    return estimate(t)


# ------------------------------------------------------------------------ edges and shift
def test_a_held_button_acts_once(rig):
    out = []
    for _ in range(10):
        out += sticks(rig, bit(B_GAIN_INC))
    assert texts(out) == [("#Gain is 75%", 6)] and gains(out)[-1] == 0.75
    out = sticks(rig, 0) + sticks(rig, bit(B_GAIN_INC))
    assert texts(out) == [("#Gain is 100%", 6)]


def test_shift_selects_the_shift_functions(rig):
    out = press(rig, B_SHIFT, B_GAIN_INC)        # shift + 11: k_trim_pitch_dec (no-op here)
    assert texts(out) == [] and rig.core.joystick.gain == 0.5
    set_param(rig, "BTN7_SFUNCTION", 3)          # shift + 7: arm; 7 alone: mount center
    press(rig, 7)
    assert not rig.core.vehicle.armed
    press(rig, B_SHIFT, 7)
    assert rig.core.vehicle.armed


def test_buttons2_are_buttons_16_to_31(rig):
    set_param(rig, "BTN20_FUNCTION", 3)
    sticks(rig, 0, buttons2=1 << 4)
    assert rig.core.vehicle.armed


def test_only_my_gcs_presses_buttons(rig):
    from gcs_rig import Station
    other = Station(77)
    rig.send(other, other.mav.manual_control_encode(1, 0, 0, 500, 0, bit(B_ARM)))
    assert not rig.core.vehicle.armed


# ------------------------------------------------------------------------ input hold
def test_input_hold(rig):
    assert texts(press(rig, B_INPUT_HOLD)) == []           # disarmed: nothing
    press(rig, B_ARM)
    sticks(rig, x=600, z=800)
    assert texts(sticks(rig, bit(B_INPUT_HOLD), x=600, z=800)) == [("#Input Hold Set", 6)]
    sticks(rig, x=900, z=800)                    # held until the sticks come back to neutral
    p = rig.surface.pilot
    assert (p.x, p.z) == pytest.approx((0.3, -0.3))
    sticks(rig)                                  # neutral: the hold is the trim from now on
    sticks(rig, x=100)
    assert rig.surface.pilot.x == pytest.approx(0.35)
    out = sticks(rig, 0) + sticks(rig, bit(B_INPUT_HOLD))
    assert texts(out) == [("#Input Hold Disabled", 6)]
    sticks(rig, 0, x=100)
    assert rig.surface.pilot.x == pytest.approx(0.05)


def test_disarming_clears_the_input_hold(rig):
    press(rig, B_ARM)
    sticks(rig, x=600)
    sticks(rig, bit(B_INPUT_HOLD), x=600)
    press(rig, B_DISARM)
    rig.step()
    assert rig.core.joystick.trim == (0, 0, 0)


# ------------------------------------------------------------------------ the pure machine
def test_joystick_is_pure_and_returns_actions():
    js = Joystick()
    s, actions = js.manual_control(0, 0, 500, 0, bit(B_DEPTH_HOLD), armed=False)
    assert actions == [SetMode(Mode.ALT_HOLD)] and (s.x, s.z) == (0.0, 0.0)
    _, actions = js.manual_control(0, 0, 500, 0, bit(B_DEPTH_HOLD), armed=False)
    assert actions == []
    s, _ = js.manual_control(float("nan"), 40000, 500, 0, 0, armed=False)
    assert (s.x, s.y) == (0.0, 1.0)              # beyond full stick: clamped at 1900 PWM
