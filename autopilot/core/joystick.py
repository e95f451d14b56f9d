"""The gamepad as ArduSub flies it: MANUAL_CONTROL's button bits mapped to functions by the
BTNn_FUNCTION / BTNn_SFUNCTION parameters, a shift button, the pilot gain and the input hold.
A pure state machine: each MANUAL_CONTROL goes in (sticks, buttons, armed), the scaled sticks
and the actions come out; the vehicle core (autopilot/core/vehicle_core.py) carries out the
actions through the same checks as COMMAND_LONG arming and SET_MODE. No I/O, no clock.

Sources (ArduPilot master):

- Function numbers: libraries/AP_JSButton/AP_JSButton.h ``button_function_t`` (k_none 0,
  k_shift 1, k_arm_toggle 2, k_arm 3, k_disarm 4, k_mode_manual 5 ... k_mode_surftrak 13,
  mount 21-27, lights 31-36, gain 41-43, trims 44-47, k_input_hold_set 48,
  k_roll_pitch_toggle 49, relays 51-59 and 101-107, servos 61-87, custom 91-96, scripts
  108-111). Only what this vehicle has acts; the rest (mount, lights, camera, relays, servos,
  trims, scripts) is accepted and does nothing, as ArduSub on a vehicle without them.
- The default table: ArduSub/joystick.cpp ``default_js_buttons`` (buttons 0-15; 16-31 none).
- 32 buttons: ``buttons`` bits 0-15 and ``buttons2`` bits 16-31 (``all_buttons``); a button
  whose FUNCTION is shift held in the same message selects every button's SFUNCTION.
- The gain: JS_GAIN_DEFAULT / _MIN / _MAX / _STEPS (ArduSub/Parameters.cpp), ``init_joystick``
  for the boot value, gain_inc / gain_dec step by (max - min) / (steps - 1) within [min, max]
  ("#Gain is 50%"), gain_toggle flips 0.5 / 1.0 ("#Gain: 50%"), at MAV_SEVERITY_INFO.
- Sticks (``transform_manual_control_to_rc_override``): x, y, r scaled by 0.4 gain to PWM
  +-400 (so full stick is the gain), z by 0.8 gain JS_THR_GAIN around 500, each clamped to
  1100-1900 PWM, i.e. to [-1, 1] here.
- Input hold (k_input_hold_set, armed only): the x, y, z of the last message become trims
  when more than 50 from neutral ("#Input Hold Set" / "#Input Hold Disabled"); the sticks are
  ignored until all three return within 50 of neutral; disarming clears it.
- Edges: a function acts on the press (a held button does not act again: ArduSub's
  ``buttons_prev``). ArduSub re-runs arm / disarm / mode functions on every message while held;
  acting once gives the same state without a text per message when a check refuses, and keeps
  a held arm_toggle from toggling at the message rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

N_BUTTONS = 32
K_NONE, K_SHIFT, K_ARM_TOGGLE, K_ARM, K_DISARM = 0, 1, 2, 3, 4
K_GAIN_TOGGLE, K_GAIN_INC, K_GAIN_DEC, K_INPUT_HOLD_SET = 41, 42, 43, 48
# k_mode_* -> ArduSub's custom mode (Mode numbers; CIRCLE 7, ACRO 1 and SURFTRAK 21 are not
# flown here: the vehicle refuses them as it refuses them in SET_MODE)
MODE_FUNCTIONS = {5: 19, 6: 0, 7: 2, 8: 16, 9: 3, 10: 7, 11: 4, 12: 1, 13: 21}

# AP_JSButton.h: every function number ArduSub defines (the parameters' allowed values)
FUNCTION_NUMBERS = tuple(sorted(
    set(range(0, 14)) | set(range(21, 28)) | set(range(31, 37)) | set(range(41, 50))
    | set(range(51, 60)) | set(range(61, 88)) | set(range(91, 97)) | set(range(101, 112))))

# ArduSub/joystick.cpp default_js_buttons: (function, shift function) of buttons 0-15
DEFAULT_BUTTONS = (
    (K_NONE, K_NONE), (5, K_NONE), (7, K_NONE), (6, K_NONE),      # -, manual, depth hold, stab.
    (K_DISARM, K_NONE), (K_SHIFT, K_NONE), (K_ARM, K_NONE), (21, K_NONE),   # mount center
    (K_INPUT_HOLD_SET, K_NONE), (23, 27), (22, 26),              # tilt down / pan left, up / right
    (K_GAIN_INC, 47), (K_GAIN_DEC, 46),                          # trim pitch dec, inc
    (33, 45), (32, 44), (K_NONE, K_NONE),                        # lights dim / brighter, trim roll
) + ((K_NONE, K_NONE),) * 16

HOLD_DEADBAND = 50          # MANUAL_CONTROL units (joystick.cpp)


@dataclass(frozen=True)
class JoystickSettings:
    functions: tuple = DEFAULT_BUTTONS        # (function, shift function) per button
    gain_default: float = 0.5                 # JS_GAIN_DEFAULT
    gain_min: float = 0.25                    # JS_GAIN_MIN
    gain_max: float = 1.0                     # JS_GAIN_MAX
    gain_steps: int = 4                       # JS_GAIN_STEPS
    throttle_gain: float = 1.0                # JS_THR_GAIN

    @classmethod
    def from_params(cls, get) -> "JoystickSettings":
        fns = tuple((int(get(f"BTN{i}_FUNCTION")), int(get(f"BTN{i}_SFUNCTION")))
                    for i in range(N_BUTTONS))
        return cls(fns, float(get("JS_GAIN_DEFAULT")), float(get("JS_GAIN_MIN")),
                   float(get("JS_GAIN_MAX")), int(get("JS_GAIN_STEPS")),
                   float(get("JS_THR_GAIN")))


# ---------------------------------------------------------------- what comes out
@dataclass(frozen=True)
class Arm:
    pass


@dataclass(frozen=True)
class Disarm:
    pass


@dataclass(frozen=True)
class SetMode:
    mode: int


@dataclass(frozen=True)
class Notice:
    """A STATUSTEXT at MAV_SEVERITY_INFO (the gain, the input hold)."""

    text: str


@dataclass(frozen=True)
class GainChanged:
    gain: float               # also reported as NAMED_VALUE_FLOAT "PilotGain"


@dataclass(frozen=True)
class Sticks:
    """The sticks after gain and hold, each in [-1, 1]: x forward, y right, z up, r yaw right."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    r: float = 0.0


def initial_gain(s: JoystickSettings) -> float:
    """ArduSub init_joystick: JS_GAIN_DEFAULT when inside [min, max] (or one step), else the
    step nearest the middle."""
    steps = max(1, int(s.gain_steps))
    if steps == 1 or s.gain_min - 0.01 < s.gain_default < s.gain_max + 0.01:
        gain = min(max(s.gain_default, s.gain_min), s.gain_max)
    else:
        gain = s.gain_min + (steps // 2 - 1) * (s.gain_max - s.gain_min) / (steps - 1)
    return min(max(gain, 0.1), 1.0)


def _clamp_unit(v: float) -> float:
    return max(-1.0, min(1.0, v)) if math.isfinite(v) else 0.0


def _finite_int(v) -> int:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return 0
    return int(f) if math.isfinite(f) else 0


class Joystick:
    def __init__(self, settings: JoystickSettings | None = None):
        self.settings = settings or JoystickSettings()
        self.gain = initial_gain(self.settings)
        self.buttons_prev = 0
        self.low_gain = False                  # gain_toggle's state
        self.trim = (0, 0, 0)                  # input hold: x, y, z - 500
        self.hold_engaged = False
        self.reset_since_hold = True
        self.last = (0, 0, 500)                # x, y, z of the previous message

    def function(self, button: int, shift: bool) -> int:
        f, sf = self.settings.functions[button]
        return sf if shift else f

    # ------------------------------------------------------------------ one MANUAL_CONTROL
    def manual_control(self, x, y, z, r, buttons: int, armed: bool) -> tuple[Sticks, list]:
        """The scaled sticks and the actions of the buttons pressed in this message."""
        x, y, z, r = (_finite_int(v) for v in (x, y, z, r))
        buttons = _finite_int(buttons) & 0xFFFFFFFF
        shift = any(buttons >> i & 1 and self.function(i, False) == K_SHIFT
                    for i in range(N_BUTTONS))
        actions: list = []
        for i in range(N_BUTTONS):
            if buttons >> i & 1 and not self.buttons_prev >> i & 1:
                actions += self._press(self.function(i, shift), armed)
        self.buttons_prev = buttons
        sticks = self._sticks(x, y, z, r)
        self.last = (x, y, z)
        return sticks, actions

    def _press(self, fn: int, armed: bool) -> list:
        if fn == K_ARM or (fn == K_ARM_TOGGLE and not armed):
            return [Arm()]
        if fn == K_DISARM or fn == K_ARM_TOGGLE:
            return [Disarm()]
        if fn in MODE_FUNCTIONS:
            return [SetMode(MODE_FUNCTIONS[fn])]
        if fn in (K_GAIN_INC, K_GAIN_DEC, K_GAIN_TOGGLE):
            return self._gain(fn)
        if fn == K_INPUT_HOLD_SET and armed:
            return self._input_hold()
        return []

    def _gain(self, fn: int) -> list:
        s = self.settings
        if fn == K_GAIN_TOGGLE:
            self.low_gain = not self.low_gain
            self.gain = 0.5 if self.low_gain else 1.0
            text = f"#Gain: {self.gain * 100:2.0f}%"
        else:
            lo = min(max(s.gain_min, 0.1), 0.8)
            hi = min(max(s.gain_max, lo), 1.0)
            steps = min(max(int(s.gain_steps), 1), 10)
            if steps == 1:
                self.gain = min(max(s.gain_default, lo), hi)
            else:
                step = (hi - lo) / (steps - 1) * (1 if fn == K_GAIN_INC else -1)
                self.gain = min(max(self.gain + step, lo), hi)
            text = f"#Gain is {self.gain * 100:2.0f}%"
        return [GainChanged(self.gain), Notice(text)]

    def _input_hold(self) -> list:
        x, y, z = self.last
        self.trim = (x if abs(x) > HOLD_DEADBAND else 0, y if abs(y) > HOLD_DEADBAND else 0,
                     z - 500 if abs(z - 500) > HOLD_DEADBAND else 0)
        was = self.hold_engaged
        self.hold_engaged = any(self.trim)
        self.reset_since_hold = not self.hold_engaged
        if self.hold_engaged:
            return [Notice("#Input Hold Set")]
        return [Notice("#Input Hold Disabled")] if was else []

    def clear_hold(self) -> None:
        """Disarmed (ArduSub clear_input_hold)."""
        self.trim = (0, 0, 0)
        self.hold_engaged = False
        self.reset_since_hold = True

    def _sticks(self, x: int, y: int, z: int, r: int) -> Sticks:
        tx, ty, tz = self.trim
        if not self.reset_since_hold:
            xt, yt, zt = tx, ty, tz + 500
            self.reset_since_hold = (abs(z - 500) < HOLD_DEADBAND and abs(y) < HOLD_DEADBAND
                                     and abs(x) < HOLD_DEADBAND)
        else:
            xt, yt, zt = x + tx, y + ty, z + tz
        g = self.gain
        return Sticks(_clamp_unit(xt * g / 1000.0), _clamp_unit(yt * g / 1000.0),
                      _clamp_unit((zt - 500) / 500.0 * g * self.settings.throttle_gain),
                      _clamp_unit(r * g / 1000.0))
