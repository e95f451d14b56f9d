"""The pilot's sticks in a full ``rov-sitl`` run, as a ground station sends them: RC_CHANNELS_OVERRIDE
(MAVProxy's ``rc 3 1300``, ArduPilot's autotest) and MANUAL_CONTROL (QGroundControl's joystick).
In ALT_HOLD the throttle moves the depth target and, centred, the depth holds within 0.3 m of it
for 5 s; in STABILIZE the yaw stick turns the vehicle and, centred, the heading holds within
2 deg of its target for 5 s. Every check on the vehicle's clock (time_boot_ms)."""
from __future__ import annotations

import pytest

from sub_gcs import ALT_HOLD, STABILIZE, SubGcs, wrap_deg

SPEEDUP = 4


@pytest.fixture
def gcs():
    g = SubGcs(SPEEDUP)
    yield g
    g.close()


def _inputs(gcs: SubGcs, how: str):
    """(neutral, throttle down, yaw right) for this input path."""
    if how == "rc":
        return (lambda: gcs.rc(), lambda: gcs.rc(thr=1300), lambda: gcs.rc(yaw=1800))
    # MANUAL_CONTROL at JS_GAIN 0.5: z 100 -> 0.4 down, r 1000 -> 0.5 yaw right
    return (lambda: gcs.manual(), lambda: gcs.manual(z=100), lambda: gcs.manual(r=1000))


@pytest.mark.parametrize("how", ["rc", "manual"])
def test_alt_hold_throttle_then_stabilize_yaw(gcs, how):
    neutral, down, yaw_right = _inputs(gcs, how)
    neutral()
    gcs.connect_and_arm(ALT_HOLD)
    start = gcs.samples[-1]
    down()
    gcs.run_for(8.0)
    neutral()
    settle = gcs.run_for(5.0)
    target = settle[-1].target_depth
    assert target > start.depth + 1.2, (start.depth, target)        # the stick moved it down
    held = gcs.run_for(5.0)
    assert all(s.mode == ALT_HOLD for s in held)
    assert max(abs(s.target_depth - target) for s in held) < 0.02   # centred: target still
    depth_err = max(abs(s.depth - target) for s in held)
    assert depth_err < 0.3, depth_err
    print(f"\n{how}: depth target {target:.2f} m, max depth error {depth_err:.3f} m")

    gcs.set_mode(STABILIZE)
    before = gcs.samples[-1].yaw_deg
    yaw_right()
    gcs.run_for(4.0)
    neutral()
    gcs.run_for(5.0)
    held = gcs.run_for(5.0)
    assert all(s.mode == STABILIZE for s in held)
    heading = held[0].nav_bearing_deg
    turned = wrap_deg(heading - before)
    assert turned > 30.0, (before, heading)                         # the stick turned it right
    assert max(abs(wrap_deg(s.nav_bearing_deg - heading)) for s in held) < 0.5
    yaw_err = max(abs(wrap_deg(s.yaw_deg - heading)) for s in held)
    assert yaw_err < 2.0, yaw_err
    print(f"{how}: turned {turned:.1f} deg, max heading error {yaw_err:.2f} deg")
