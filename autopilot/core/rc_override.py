"""The pilot's channels as ArduSub holds them: RC_CHANNELS_OVERRIDE and MANUAL_CONTROL write the
same override slots, the newest write of each channel wins, and a slot not refreshed within
RC_OVERRIDE_TIME reverts to neutral. The sticks the modes fly (``PilotInput``) are read from the
slots at each tick. Pure: no I/O, no clock (times come in, the vehicle's sensor time).

Sources (ArduPilot master):

- Channel map: ArduSub's RCMAP defaults (ArduSub/radio.cpp, joystick.cpp
  ``transform_manual_control_to_rc_override``): channel 1 pitch, 2 roll, 3 throttle (heave, up
  above 1500), 4 yaw, 5 forward, 6 lateral. Pitch and roll are held but fly nothing here: the
  vehicle is 4-DOF (surge, sway, heave, yaw).
- Scaling: RC1-6 MIN 1100, TRIM 1500, MAX 1900; ``norm_input`` (pwm - 1500) / 400 clamped to
  [-1, 1]. RC override values are not scaled by the pilot gain: JS_GAIN applies inside
  ``transform_manual_control_to_rc_override``, i.e. to MANUAL_CONTROL only (autopilot/core/
  joystick.py), which writes the gained sticks into the same slots.
- Release: libraries/GCS_MAVLink/GCS_Common.cpp ``handle_rc_channels_override`` (and common.xml):
  channels 1-8, UINT16_MAX leaves the slot as it is, 0 releases it; channels 9-18, 0 and
  UINT16_MAX leave it, UINT16_MAX - 1 releases it. A released slot is neutral (this vehicle has
  no RC receiver to fall back to).
- Timeout: RC_OVERRIDE_TIME (libraries/RC_Channel/RC_Channels_VarInfo.h, default 3 s): a slot
  older than that is dropped; 0 disables overrides altogether, a negative value never times out.
- Only SYSID_MYGCS may write (GCS_MAVLink_Sub.cpp: ``if (!gcs().sysid_is_gcs(msg.sysid))
  break;``): the MAVLink surface filters (autopilot/mavlink/gcs_filter.py). Each accepted
  override also feeds the pilot-input failsafe (``failsafe.last_pilot_input_ms``) and counts
  as the GCS's heartbeat (``sysid_mygcs_seen``).
- Report (RC_CHANNELS, GCS_Common.cpp ``send_rc_channels``: ``rc().get_radio_in``): each held
  slot as the PWM the vehicle acts on; with no override, channels 1-6 at 1500 (ArduSub holds
  them at trim with no pilot input, joystick.cpp ``set_neutral_controls``) and the rest 0 (no
  receiver).
"""
from __future__ import annotations

import math

from autopilot.guidance.modes import PilotInput

N_CHANNELS = 18
UINT16_MAX = 0xFFFF
RC_MIN, RC_TRIM, RC_MAX = 1100, 1500, 1900
PITCH, ROLL, THROTTLE, YAW, FORWARD, LATERAL = range(6)   # 0-based: channel n is index n - 1
PILOT_CHANNELS = 6                   # channels 1-6: the sticks, neutral when not overridden


def pwm_to_unit(pwm: float) -> float:
    """``norm_input`` of a channel with ArduSub's MIN / TRIM / MAX."""
    if not math.isfinite(pwm):
        return 0.0
    if pwm >= RC_TRIM:
        v = (pwm - RC_TRIM) / (RC_MAX - RC_TRIM)
    else:
        v = (pwm - RC_TRIM) / (RC_TRIM - RC_MIN)
    return max(-1.0, min(1.0, v))


def unit_to_pwm(unit: float) -> int:
    """The inverse of ``pwm_to_unit`` on [-1, 1]."""
    span = RC_MAX - RC_TRIM if unit >= 0 else RC_TRIM - RC_MIN
    return int(round(RC_TRIM + span * unit))


class RcOverride:
    def __init__(self, timeout_s: float = 3.0):
        self.timeout_s = timeout_s                   # RC_OVERRIDE_TIME
        self.value: list[float | None] = [None] * N_CHANNELS   # unit, None: not overridden
        self.time: list[float] = [-math.inf] * N_CHANNELS
        self.last_input_s = -math.inf                # the newest write of any slot
        self.used = False                            # anything ever written

    def _set(self, ch: int, unit: float | None, t: float) -> None:
        self.value[ch] = unit
        self.time[ch] = t

    def rc_channels_override(self, t: float, raw) -> None:
        """One RC_CHANNELS_OVERRIDE: ``raw`` its chan1_raw .. chan18_raw (missing ones: ignore)."""
        raw = list(raw)[:N_CHANNELS]
        for ch, v in enumerate(raw):
            try:
                v = int(v)
            except (TypeError, ValueError):
                continue
            if ch < 8:
                if v == UINT16_MAX:
                    continue
                self._set(ch, None if v == 0 else pwm_to_unit(v), t)
            elif v not in (0, UINT16_MAX):
                self._set(ch, None if v == UINT16_MAX - 1 else pwm_to_unit(v), t)
        self.last_input_s = t
        self.used = True

    def manual_control(self, t: float, x: float, y: float, up: float, r: float) -> None:
        """The gained MANUAL_CONTROL sticks ([-1, 1]; ``up`` the throttle, up positive) into
        the slots, as transform_manual_control_to_rc_override writes channels 1-6."""
        for ch, v in ((PITCH, 0.0), (ROLL, 0.0), (THROTTLE, up), (YAW, r), (FORWARD, x),
                      (LATERAL, y)):
            self._set(ch, max(-1.0, min(1.0, v)) if math.isfinite(v) else 0.0, t)
        self.last_input_s = t
        self.used = True

    def held(self, ch: int, t: float) -> float | None:
        """The slot's value at ``t``; None when released, timed out or overrides disabled."""
        v, age = self.value[ch], t - self.time[ch]
        if v is None or self.timeout_s == 0:
            return None
        if self.timeout_s > 0 and age > self.timeout_s:
            self.value[ch] = None                    # RC_Channels: the override is cleared
            return None
        return v

    def channel(self, ch: int, t: float) -> float:
        """The slot's value at ``t`` (0, neutral, when not held)."""
        v = self.held(ch, t)
        return 0.0 if v is None else v

    def pwm(self, t: float) -> list[int]:
        """RC_CHANNELS' chan1_raw .. chan18_raw at ``t`` (see Report above)."""
        out = []
        for ch in range(N_CHANNELS):
            v = self.held(ch, t)
            out.append(unit_to_pwm(v) if v is not None else RC_TRIM if ch < PILOT_CHANNELS else 0)
        return out

    def pilot(self, t: float) -> PilotInput:
        """The sticks the modes fly at ``t``: PilotInput's z is down, the throttle up."""
        return PilotInput(self.channel(FORWARD, t), self.channel(LATERAL, t),
                          -self.channel(THROTTLE, t), self.channel(YAW, t),
                          self.last_input_s)
