"""ThrusterHealth: silent / faulted / ok from the ESC reports, events, and the allocator mask."""
import math

import pytest

from autopilot.allocation import Allocator
from autopilot.messages import ThrusterReport
from autopilot.model import load_frame
from autopilot.thruster_health import (FAULTED, MAV_SEVERITY_CRITICAL, MAV_SEVERITY_NOTICE, OK,
                                       SILENT, HealthEvent, ThrusterHealth, event_text)

NAMES = ("front_right", "front_left", "rear_right", "rear_left", "vertical_right",
         "vertical_left")


def reports(t, n=6, silent=(), faulted=(), never=()):
    """One report per thruster, heard at ``t`` except ``silent`` (at -10 s) and ``never``."""
    out = []
    for i in range(n):
        seen = None if i in never else (-10.0 if i in silent else t)
        out.append(ThrusterReport(i, seen, faulted=i in faulted))
    return out


@pytest.fixture
def health():
    return ThrusterHealth(6, timeout_s=0.5, names=NAMES)


def test_all_ok_without_events(health):
    for k in range(10):
        assert health.update(0.1 * k, reports(0.1 * k)) == []
        assert not health.changed
    assert health.all_healthy and health.healthy == (True,) * 6 and health.states == (OK,) * 6


def test_no_feedback_stays_healthy(health):
    for t in (0.0, 1.0, 100.0):
        assert health.update(t, None) == [] and not health.changed
    assert health.all_healthy


def test_silent_then_back(health):
    health.update(0.0, reports(0.0))
    events = health.update(1.0, reports(1.0, silent={3}))
    assert events == [HealthEvent(3, SILENT, "Thruster 4 (rear_left) ESC silent: re-allocating",
                                  MAV_SEVERITY_CRITICAL)]
    assert health.changed and health.healthy == (True, True, True, False, True, True)
    assert health.update(1.1, reports(1.1, silent={3})) == [] and not health.changed
    events = health.update(1.2, reports(1.2))
    assert [(e.thruster, e.state, e.text, e.severity) for e in events] == [
        (3, OK, "Thruster 4 (rear_left) ESC back", MAV_SEVERITY_NOTICE)]
    assert health.changed and health.all_healthy


def test_timeout_boundary(health):
    health.update(0.0, reports(0.0))
    quiet = [ThrusterReport(i, 0.0) for i in range(6)]
    assert health.update(0.5, quiet) == []                  # exactly timeout_s: not yet
    assert len(health.update(0.5001, quiet)) == 6


def test_never_heard_counts_from_the_first_update(health):
    assert health.update(10.0, reports(10.0, never={0})) == []
    assert health.update(10.5, reports(10.5, never={0})) == []
    events = health.update(10.6, reports(10.6, never={0}))
    assert [e.thruster for e in events] == [0] and health.states[0] == SILENT
    missing = [r for r in reports(10.7) if r.thruster != 5]   # 0 heard, no report for 5
    events = health.update(11.0, missing)
    assert [(e.thruster, e.state) for e in events] == [(0, OK), (5, SILENT)]


def test_fault_latches_until_reset(health):
    health.update(0.0, reports(0.0))
    events = health.update(0.1, reports(0.1, faulted={1}))
    assert events == [HealthEvent(1, FAULTED, "Thruster 2 (front_left) ESC fault",
                                  MAV_SEVERITY_CRITICAL)]
    assert health.changed and not health.healthy[1]
    for t in (0.2, 5.0, 60.0):                               # report clear: still out
        assert health.update(t, reports(t)) == [] and health.states[1] == FAULTED
    assert health.update(61.0, reports(61.0, silent={1})) == []   # faulted beats silent
    health.reset()                                           # disarm
    assert health.states[1] == FAULTED                       # re-evaluated on the next update
    events = health.update(61.1, reports(61.1))
    assert [(e.thruster, e.state) for e in events] == [(1, OK)] and health.all_healthy


def test_reset_while_still_faulted_stays_out_quietly(health):
    health.update(0.0, reports(0.0, faulted={2}))
    health.reset()
    assert health.update(0.1, reports(0.1, faulted={2})) == []
    assert health.states[2] == FAULTED and not health.changed


def test_silent_to_faulted_keeps_the_mask(health):
    health.update(0.0, reports(0.0))
    health.update(1.0, reports(1.0, silent={4}))
    events = health.update(1.1, reports(1.1, faulted={4}))
    assert [(e.thruster, e.state) for e in events] == [(4, FAULTED)]
    assert not health.changed                                # unhealthy either way


def test_nan_and_negative_times(health):
    assert health.update(math.nan, reports(0.0)) == [] and not health.changed
    assert health.update(-5.0, reports(-5.0)) == []
    assert health.update(-4.0, reports(-4.0, silent={0}))[0].thruster == 0
    nan_seen = [ThrusterReport(i, math.nan if i == 1 else -3.0) for i in range(6)]
    assert [e.thruster for e in health.update(-3.0, nan_seen)] == [0, 1]   # 0 back, 1 gone
    assert health.update(math.inf, reports(0.0)) == []
    health.update(-100.0, reports(-3.0))                     # clock jumped back: fresh
    assert health.all_healthy


def test_foreign_reports_are_ignored(health):
    rs = reports(0.0) + [ThrusterReport(17, 0.0, faulted=True), ThrusterReport(-1, 0.0)]
    assert health.update(0.0, rs) == [] and health.all_healthy


def test_texts_fit_a_statustext():
    long = ThrusterHealth(2, names=("a" * 60, "é" * 40))
    events = long.update(0.0, [ThrusterReport(0, 0.0, faulted=True), ThrusterReport(1, None)])
    events += long.update(1.0, [ThrusterReport(0, 1.0, faulted=True), ThrusterReport(1, None)])
    texts = [e.text for e in events]
    assert len(texts) == 2 and all(len(t.encode()) <= 50 for t in texts)
    assert texts[0].startswith("Thruster 1 (aaa") and texts[0].endswith(") ESC fault")
    assert texts[1].endswith("ESC silent: re-allocating")
    assert event_text(7, None, "ESC back") == "Thruster 8 ESC back"
    assert event_text(7, "x" * 100, "y" * 45) == "Thruster 8 " + "y" * 45   # no room: no name
    unnamed = ThrusterHealth(1)
    unnamed.update(0.0, [ThrusterReport(0, 0.0, faulted=True)])
    assert unnamed.update(0.0, []) == []


def test_bad_arguments():
    with pytest.raises(ValueError):
        ThrusterHealth(0)
    with pytest.raises(ValueError):
        ThrusterHealth(6, timeout_s=0.0)
    with pytest.raises(ValueError):
        ThrusterHealth(6, timeout_s=math.nan)
    with pytest.raises(ValueError):
        ThrusterHealth(6, names=NAMES[:5])


def test_allocator_takes_the_mask():
    """A lost horizontal thruster: the other three still give a pure 40 N surge."""
    frame = load_frame("vectored6")
    names = [t.name for t in frame.thrusters]
    health = ThrusterHealth(len(names), names=names)
    alloc = Allocator(frame)
    health.update(0.0, reports(0.0))
    events = health.update(1.0, reports(1.0, silent={names.index("rear_left")}))
    assert health.changed and events[0].text.startswith("Thruster 4 (rear_left)")
    alloc.set_healthy(health.healthy)
    out = alloc.allocate((40.0, 0.0, 0.0, 0.0))
    assert not out.saturated
    assert out.tau_achieved == pytest.approx((40.0, 0.0, 0.0, 0.0), abs=1e-9)
    assert out.thrust_n[3] == 0.0 and out.commands[3] == 0.0
    assert out.thrust_n[4:] == (0.0, 0.0)                   # the verticals stay out of it
