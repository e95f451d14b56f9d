"""RC_CHANNELS_OVERRIDE as ArduSub takes it (autopilot/core/rc_override.py): ArduSub's channel
map (1 pitch, 2 roll, 3 throttle, 4 yaw, 5 forward, 6 lateral), 1100-1900 us around 1500, the
MAVLink spec's release values, RC_OVERRIDE_TIME, only from SYSID_MYGCS, the same slots as
MANUAL_CONTROL. A real vehicle core behind its surface, real MAVLink 2 frames (tests/gcs_rig.py)."""
from __future__ import annotations

import math

import pytest

from autopilot.core.rc_override import RcOverride, pwm_to_unit
from gcs_rig import Rig, Station

U = 65535


def override(rig: Rig, chans, station: Station | None = None) -> list:
    s = station or rig.gcs
    c = list(chans) + [U] * (8 - len(chans))
    return rig.send(s, s.mav.rc_channels_override_encode(1, 1, *c[:8]))


def pilot(rig: Rig):
    return rig.core.rc.pilot(rig.t)


@pytest.fixture
def rig():
    r = Rig()
    r.step(n=5)
    return r


def test_pwm_scaling():
    assert pwm_to_unit(1500) == 0.0
    assert pwm_to_unit(1900) == 1.0 and pwm_to_unit(1100) == -1.0
    assert pwm_to_unit(1600) == pytest.approx(0.25)
    assert pwm_to_unit(2100) == 1.0 and pwm_to_unit(900) == -1.0
    assert pwm_to_unit(math.nan) == 0.0


def test_channel_map_as_ardusub(rig):
    override(rig, [1900, 1900, 1600, 1300, 1700, 1200])    # pitch, roll, thr, yaw, fwd, lat
    p = pilot(rig)
    assert (p.x, p.y, p.z, p.r) == pytest.approx((0.5, -0.75, -0.25, -0.5))   # z down
    assert p.time_s == rig.t


def test_not_scaled_by_the_pilot_gain(rig):
    assert rig.core.joystick.gain == 0.5
    override(rig, [0, 0, 0, 0, 1900])
    assert pilot(rig).x == 1.0


def test_release_and_ignore(rig):
    override(rig, [0, 0, 1600, 1600, 1600, 1600])
    override(rig, [U, U, U, 0, U, U])         # UINT16_MAX: unchanged; 0: released
    p = pilot(rig)
    assert (p.x, p.y, p.z, p.r) == pytest.approx((0.25, 0.25, -0.25, 0.0))


def test_channels_9_to_18_release_semantics():
    rc = RcOverride()
    rc.rc_channels_override(0.0, [U] * 8 + [1700, 0, U, U - 1])
    assert rc.value[8] == pytest.approx(0.5) and rc.value[9] is None
    rc.rc_channels_override(0.1, [U] * 8 + [0, 0, 0, 0])       # 0 ignores on 9-18
    assert rc.value[8] == pytest.approx(0.5)
    rc.rc_channels_override(0.2, [U] * 8 + [U - 1])            # UINT16_MAX - 1 releases
    assert rc.value[8] is None


def test_timeout_reverts_to_neutral(rig):
    override(rig, [0, 0, 1700, 0, 1700])
    rig.step(dt=0.5, n=5)                      # 2.5 s: still held
    assert pilot(rig).x == pytest.approx(0.5)
    rig.step(dt=0.5, n=2)                      # 3.5 s > RC_OVERRIDE_TIME
    p = pilot(rig)
    assert (p.x, p.z) == (0.0, 0.0)


def test_timeout_parameter():
    rc = RcOverride(timeout_s=-1.0)            # never times out
    rc.rc_channels_override(0.0, [0, 0, 0, 0, 1900])
    assert rc.pilot(1e6).x == 1.0
    rc.timeout_s = 0.0                         # overrides disabled
    assert rc.pilot(0.0).x == 0.0


def test_rc_override_time_is_a_parameter(rig):
    rig.core.params.set("RC_OVERRIDE_TIME", 10.0)
    assert rig.core.rc.timeout_s == 10.0


def test_only_from_my_gcs(rig):
    other = Station(7)
    override(rig, [0, 0, 0, 0, 1900], other)
    assert not rig.core.rc.used and pilot(rig).x == 0.0


def test_not_for_another_vehicle(rig):
    s = rig.gcs
    rig.send(s, s.mav.rc_channels_override_encode(2, 1, 0, 0, 0, 0, 1900, 0, 0, 0))
    assert not rig.core.rc.used


def test_manual_control_and_override_share_the_slots(rig):
    s = rig.gcs
    rig.send(s, s.mav.manual_control_encode(1, 1000, 0, 500, 0, 0, 0))   # x 0.5 (gain 0.5)
    assert pilot(rig).x == pytest.approx(0.5)
    override(rig, [U, U, 1700])                # throttle only: forward stays the joystick's
    p = pilot(rig)
    assert (p.x, p.z) == pytest.approx((0.5, -0.5))
    rig.send(s, s.mav.manual_control_encode(1, 0, 0, 500, 0, 0, 0))      # writes all six
    p = pilot(rig)
    assert (p.x, p.z) == (0.0, 0.0)


def test_override_feeds_pilot_failsafe_and_gcs_heartbeat(rig):
    override(rig, [0, 0, 1500])
    assert rig.surface.heartbeats.age(rig.t) == pytest.approx(0.0)
    step = rig.core.step(rig.t, rig.core.pipeline.estimate or _est(rig.t), None,
                         rig.surface.ground_input(rig.t))
    assert step is not None and rig.core.rc.last_input_s == rig.t


def test_manual_mode_flies_the_override(rig):
    core = rig.core
    assert core.vehicle.mode == 19             # MANUAL: the default scenario's first mode
    override(rig, [0, 0, 0, 0, 1900])
    step = core.step(rig.t, _est(rig.t), None, rig.surface.ground_input(rig.t))
    assert step.setpoint.guidance.pilot_tau[0] == pytest.approx(core.guidance.s.tau_max[0])


def _est(t):
    from gcs_rig import estimate
    return estimate(t)



def rc_channels(rig: Rig):
    """The next RC_CHANNELS the vehicle streams, as the ground station parses it."""
    for _ in range(4):                         # due within a stream interval (0.25 s)
        out = rig._deliver(rig.gcs, rig.surface.report(rig.t, [], [0.0] * 6, False, None, 0.5))
        rig.step(dt=0.1)
        got = [m for m in out if m.get_type() == "RC_CHANNELS"]
        if got:
            return got[-1]
    raise AssertionError("no RC_CHANNELS streamed")


def raw(msg) -> list[int]:
    return [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]


def test_rc_channels_without_input_reports_ardusub_neutral(rig):
    m = rc_channels(rig)
    assert raw(m) == [1500] * 6 + [0] * 12     # set_neutral_controls; no receiver
    assert m.chancount == 6 and m.rssi == 255


def test_rc_channels_reports_the_held_override_then_its_timeout(rig):
    override(rig, [0, 0, 1400, 0, 1600, 0, 1300])
    m = rc_channels(rig)
    assert raw(m)[:8] == [1500, 1500, 1400, 1500, 1600, 1500, 1300, 0]
    assert m.chancount == 7
    rig.step(dt=0.5, n=8)                      # 4 s > RC_OVERRIDE_TIME
    assert raw(rc_channels(rig)) == [1500] * 6 + [0] * 12


def test_rc_channels_clamps_to_what_the_vehicle_acts_on(rig):
    override(rig, [0, 0, 0, 0, 2100, 900])
    assert raw(rc_channels(rig))[4:6] == [1900, 1100]


def test_rc_channels_is_in_the_rc_channels_stream(rig):
    tel = rig.surface.telemetry
    tel.set_stream_rate(3, 0)                  # MAV_DATA_STREAM_RC_CHANNELS off
    assert tel.interval_s(65) is None          # RC_CHANNELS
    tel.set_stream_rate(3, 2)
    assert tel.interval_s(65) == pytest.approx(0.5)
