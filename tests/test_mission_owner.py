"""A mission transfer belongs to the (sysid, compid, address) that started it: real MAVLink 2
frames from pymavlink packers (as tests/test_mission_protocol.py), with the link's
``source_addr`` set on every parsed message as autopilot/mavlink/gcs_link.py does."""
from __future__ import annotations

import random

import pytest

from autopilot.core.mission_items import MissionStore
from autopilot.mavlink.mission import MissionProtocol
from autopilot.protocol.mavlink_dialect import mavlink
from test_mission_protocol import GCS_ID, HOME, SimGcs, mission

REAL = ("127.0.0.1", 14550)
STRAY = ("127.0.0.1", 40001)


class Peer:
    def __init__(self, ids, addr):
        self.mav = mavlink.MAVLink(None, *ids)
        self.parser = mavlink.MAVLink(None, *ids)
        self.addr = addr


class Net:
    """The vehicle's mission service and its peers; sim time in steps of dt."""

    def __init__(self, proto):
        self.proto = proto
        self.vpack = mavlink.MAVLink(None, 1, 1)
        self.vparse = mavlink.MAVLink(None, 1, 1)

    def deliver(self, peer, msg, t) -> list:
        out = []
        for m in self.vparse.parse_buffer(msg.pack(peer.mav)) or []:
            m.source_addr = peer.addr
            out += self.proto.handle(m, t)
        return out

    def back(self, peer, replies) -> list:
        got = []
        for r in replies:
            got += peer.parser.parse_buffer(r.pack(self.vpack)) or []
        return got


def upload_with_stray(phase_s, n=200, stray_period_s=0.5, dt=0.005, stray=(254, 1, STRAY)):
    proto = MissionProtocol(None, MissionStore(home=HOME), max_retries=10)
    net, real = Net(proto), Peer(GCS_ID, REAL)
    other = Peer(stray[:2], stray[2])
    gcs = SimGcs(real.mav)
    items, t, next_stray, started, denied = mission(n), 0.0, 0.0, False, 0
    while gcs.state not in ("done", "failed") and t < 60.0:
        if t >= next_stray:
            next_stray += stray_period_s
            net.deliver(other, other.mav.mission_count_encode(1, 1, 3, 0), t)   # never answered
        if not started and t >= phase_s:
            gcs.start_upload(items, t)
            started = True
        replies = []
        for m in gcs.outbox:
            replies += net.deliver(real, m, t)
        gcs.outbox.clear()
        replies += proto.poll(t)
        for m in net.back(real, [r for r in replies if getattr(r, "target_system", 0) in (0, GCS_ID[0])]):
            denied += m.get_type() == "MISSION_ACK" and m.type == mavlink.MAV_MISSION_DENIED
            gcs.on_message(m, t)
        t += dt
        gcs.poll(t)
    return gcs, proto, denied


@pytest.mark.parametrize("phase_s", [0.06, 0.2, 0.26, 0.49, 0.5, 0.51, 1.3, 2.74, 2.8, 3.1])
def test_stray_count_every_half_second_does_not_stop_a_200_item_upload(phase_s):
    gcs, proto, denied = upload_with_stray(phase_s)
    assert gcs.state == "done", (gcs.error, denied)
    assert proto.store.count == 200


def test_many_phases():
    """Random phases after the stray's very first COUNT: the real GCS succeeds every time."""
    rng = random.Random(4)
    for _ in range(40):
        gcs, proto, denied = upload_with_stray(rng.uniform(0.05, 8.0), n=20)
        assert gcs.state == "done" and proto.store.count == 20 and denied == 0


def test_the_first_50ms_after_a_new_senders_count_are_its_own():
    """A COUNT within 50 ms of another sender's first one is DENIED (that sender may be a GCS
    about to send item 0); asking again succeeds."""
    gcs, proto, denied = upload_with_stray(0.01, n=20)
    assert gcs.state == "failed" and gcs.error == ("ack", mavlink.MAV_MISSION_DENIED)


def test_same_ids_from_another_address_cannot_restart_or_hold_an_upload():
    proto = MissionProtocol(None, MissionStore(home=HOME))
    net = Net(proto)
    real, spoof = Peer(GCS_ID, REAL), Peer(GCS_ID, STRAY)
    items = mission(4)
    net.deliver(real, real.mav.mission_count_encode(1, 1, 4, 0), 0.0)
    net.deliver(real, real.mav.mission_item_int_encode(1, 1, *items[0]), 0.0)
    for r in (net.deliver(spoof, spoof.mav.mission_count_encode(1, 1, 2, 0), 0.01),
              net.deliver(spoof, spoof.mav.mission_item_int_encode(1, 1, *items[1]), 0.01)):
        assert [(m.get_type(), m.type) for m in net.back(spoof, r)] == [
            ("MISSION_ACK", mavlink.MAV_MISSION_DENIED)]
    net.deliver(spoof, spoof.mav.mission_ack_encode(1, 1, 1, 0), 0.01)    # no cancel either
    assert proto.upload is not None and proto.upload.expected == 1
    for it in items[1:]:
        out = net.back(real, net.deliver(real, real.mav.mission_item_int_encode(1, 1, *it), 0.02))
    assert out[-1].get_type() == "MISSION_ACK" and out[-1].type == 0


def test_a_count_only_sender_holds_the_upload_for_its_timeouts_only():
    proto = MissionProtocol(None, MissionStore(home=HOME), item_timeout_s=0.25, max_retries=5)
    net, stray = Net(proto), Peer((254, 1), STRAY)
    t, ended = 0.0, None
    while t < 5.0 and ended is None:
        if round(t / 0.005) % 20 == 0:                    # its COUNT every 0.1 s
            net.deliver(stray, stray.mav.mission_count_encode(1, 1, 3, 0), t)
        for m in net.back(stray, proto.poll(t)):
            if m.get_type() == "MISSION_ACK":
                ended = (t, m.type)
        t += 0.005
    assert ended is not None and ended[1] == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert ended[0] <= 6 * 0.25 + 0.01


def test_a_stalled_upload_gives_way_and_its_owner_is_told():
    proto = MissionProtocol(None, MissionStore(home=HOME))
    net, a, b = Net(proto), Peer((254, 1), STRAY), Peer(GCS_ID, REAL)
    items = mission(3)
    net.deliver(a, a.mav.mission_count_encode(1, 1, 3, 0), 0.0)
    net.deliver(a, a.mav.mission_item_int_encode(1, 1, *items[0]), 0.0)
    early = net.back(b, net.deliver(b, b.mav.mission_count_encode(1, 1, 3, 0), 0.2))
    assert [m.type for m in early] == [mavlink.MAV_MISSION_DENIED]       # a is alive
    late = net.deliver(b, b.mav.mission_count_encode(1, 1, 3, 0), 0.3)   # a silent 0.3 s
    told = [m for m in late if m.get_type() == "MISSION_ACK"]
    assert [(m.target_system, m.type) for m in told] == [
        (254, mavlink.MAV_MISSION_OPERATION_CANCELLED)]
    assert proto.upload.partner == (*GCS_ID, REAL)


def test_a_download_ends_on_its_own_timeout():
    proto = MissionProtocol(None, MissionStore(home=HOME), download_timeout_s=5.0)
    net, a, b = Net(proto), Peer((254, 1), STRAY), Peer(GCS_ID, REAL)
    net.deliver(a, a.mav.mission_request_list_encode(1, 1, 0), 0.0)
    net.deliver(b, b.mav.mission_ack_encode(1, 1, 0, 0), 1.0)    # another sender's ACK
    assert len(proto._snapshots) == 1
    proto.poll(4.0)
    assert len(proto._snapshots) == 1
    proto.poll(5.1)
    assert proto._snapshots == {}
