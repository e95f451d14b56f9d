"""The vehicle side of the mission protocol (autopilot/mavlink/mission.py), without sockets.

Every message crosses a real MAVLink 2 byte stream: built by a GCS-side pymavlink instance,
packed, and parsed back by the vehicle's parser (and the vehicle's answers the other way), so
the state machine sees what it would see on the wire, float32 rounding included.
"""
import math
import random
import struct

import pytest
from hypothesis import given, settings, strategies as st, HealthCheck

from autopilot.protocol.mavlink_dialect import mavlink  # noqa: E402

from autopilot.geodesy import HomeFrame  # noqa: E402
from autopilot.mavlink.mission import (  # noqa: E402
    MissionProtocol, Refused, build_item)
from autopilot.core.mission_items import MissionItem, MissionStore  # noqa: E402

HOME = HomeFrame(47.3769, 8.5417, 0.0)
GCS_ID = (255, 190)
NAN = float("nan")
INF = float("inf")


def f32(v):
    return struct.unpack("<f", struct.pack("<f", v))[0]


def same(a, b):
    if isinstance(a, float) or isinstance(b, float):
        a, b = f32(float(a)), f32(float(b))
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


class Wire:
    """One GCS (255/190 unless told) and one vehicle, joined by packed bytes."""

    def __init__(self, proto, src=GCS_ID):
        self.proto = proto
        self.gcs = mavlink.MAVLink(None, *src)
        self.gcs_parser = mavlink.MAVLink(None, *src)
        self.vehicle_packer = mavlink.MAVLink(None, proto.sysid, proto.compid)
        self.vehicle_parser = mavlink.MAVLink(None, proto.sysid, proto.compid)
        self.vehicle_parser.robust_parsing = True

    def up(self, msg):
        """GCS message -> what the vehicle parses."""
        return self.vehicle_parser.parse_buffer(msg.pack(self.gcs)) or []

    def down(self, msgs):
        """Vehicle messages -> what the GCS parses (every reply must pack)."""
        out = []
        for m in msgs:
            out += self.gcs_parser.parse_buffer(m.pack(self.vehicle_packer)) or []
        return out

    def send(self, msg, t=0.0):
        replies = []
        for m in self.up(msg):
            replies += self.proto.handle(m, t)
        return self.down(replies)

    def poll(self, t):
        return self.down(self.proto.poll(t))

    # shorthands
    def count(self, n, t=0.0, mission_type=0, target=(1, 1)):
        return self.send(self.gcs.mission_count_encode(*target, n, mission_type), t)

    def item(self, it, t=0.0, target=(1, 1)):
        return self.send(self.gcs.mission_item_int_encode(*target, *it), t)

    def legacy_item(self, it, t=0.0):
        return self.send(self.gcs.mission_item_encode(1, 1, *it), t)


def types(msgs):
    return [m.get_type() for m in msgs]


def only(msgs, kind):
    sel = [m for m in msgs if m.get_type() == kind]
    assert len(sel) == 1, types(msgs)
    return sel[0]


# MISSION_ITEM_INT fields after the targets:
# seq, frame, command, current, autocontinue, p1, p2, p3, p4, x, y, z, mission_type
def home_fields(seq=0):
    lat, lon = int(round(HOME.lat0 * 1e7)), int(round(HOME.lon0 * 1e7))
    return [seq, 5, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, lat, lon, 0.0, 0]


def wp(seq, depth=5.0, dn=0.0, de=0.0, frame=6, command=16, p=(0.0, 0.5, 0.0, NAN), current=0):
    lat, lon, _ = HOME.to_geodetic(dn, de)
    return [seq, frame, command, current, 1, *p, int(round(lat * 1e7)), int(round(lon * 1e7)),
            -depth, 0]


def mission(n, rng=None):
    """n items: home, then a mix of every supported command."""
    rng = rng or random.Random(0)
    items = [home_fields()]
    for seq in range(1, n):
        k = seq % 10
        if k == 3:
            items.append([seq, 2, 178, 0, 1, 1.0, round(rng.uniform(0.1, 1.5), 3), -1.0, 0.0,
                          0, 0, 0.0, 0])
        elif k == 5:
            items.append([seq, 2, 115, 0, 1, round(rng.uniform(0, 360), 2), 10.0, 0.0, 0.0,
                          0, 0, 0.0, 0])
        elif k == 7:
            items.append([seq, 2, 112, 0, 1, 2.5, 0.0, 0.0, 0.0, 0, 0, 0.0, 0])
        elif k == 8:
            items.append(wp(seq, rng.uniform(0, 100), rng.uniform(-500, 500),
                            rng.uniform(-500, 500), command=19, p=(10.0, 0.0, 2.0, NAN)))
        elif k == 9:
            items.append(wp(seq, rng.uniform(0, 100), rng.uniform(-500, 500),
                            rng.uniform(-500, 500), command=17, p=(0.0, 0.0, 0.0, 90.0)))
        else:
            items.append(wp(seq, rng.uniform(0, 100), rng.uniform(-500, 500),
                            rng.uniform(-500, 500), p=(1.0, 0.5, 0.0, rng.choice([NAN, 45.0]))))
    if n > 2:
        items[-1] = [n - 1, 2, 20, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, 0]   # RTL
    return items


FIELDS = ["seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
          "param4", "x", "y", "z", "mission_type"]


def assert_item_matches(got, fields, skip=("current",)):
    for name, want in zip(FIELDS, fields):
        if name in skip:
            continue
        assert same(getattr(got, name), want), (name, getattr(got, name), want)


@pytest.fixture
def published():
    return []


@pytest.fixture
def proto(published):
    return MissionProtocol(None, MissionStore(home=HOME), on_new_mission=published.append)


def upload(w, items, t=0.0):
    replies = w.count(len(items), t)
    for it in items:
        assert types(replies) == ["MISSION_REQUEST_INT"], types(replies)
        assert replies[0].seq == it[0]
        replies = w.item(it, t)
    return replies


def install(w, n=4):
    """A held mission to be kept intact by the failures that follow."""
    items = mission(n)
    ack = only(upload(w, items), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    return w.proto.store.items


# --- a simulated ground station with its own timeouts and retries ---------------------------
class SimGcs:
    """A spec-following GCS client: upload (answers requests, resends its last message after
    1.5 s) and download (re-requests after 0.25 s), 5 retries each, then gives up."""
    ACK_TIMEOUT, ITEM_TIMEOUT, RETRIES = 1.5, 0.25, 5

    def __init__(self, mav):
        self.mav = mav
        self.outbox = []
        self.state = "idle"
        self.error = None

    def _send(self, msg, t, timeout):
        self.outbox.append(msg)
        self.last, self.deadline, self.timeout = msg, t + timeout, timeout

    def _finish(self, error=None):
        self.state, self.error = ("done" if error is None else "failed"), error

    def start_upload(self, items, t):
        self.items, self.state, self.requested, self.retries = items, "upload", set(), 0
        self._send(self.mav.mission_count_encode(1, 1, len(items), 0), t, self.ACK_TIMEOUT)

    def start_download(self, t):
        self.got, self.state, self.retries, self.n = [], "list", 0, None
        self._send(self.mav.mission_request_list_encode(1, 1, 0), t, self.ACK_TIMEOUT)

    def on_message(self, m, t):
        kind = m.get_type()
        if getattr(m, "mission_type", 0) != 0:
            return
        if self.state == "upload":
            if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and m.seq < len(self.items):
                self.requested.add(m.seq)
                self.retries = 0
                self._send(self.mav.mission_item_int_encode(1, 1, *self.items[m.seq]), t,
                           self.ACK_TIMEOUT)
            elif kind == "MISSION_ACK":
                if m.type == 0 and len(self.requested) == len(self.items):
                    self._finish()
                else:
                    self._finish(("ack", m.type))
        elif self.state == "list" and kind == "MISSION_COUNT":
            self.n, self.state, self.retries = m.count, "items", 0
            self._next(t)
        elif self.state == "items":
            if kind == "MISSION_ITEM_INT" and m.seq == len(self.got):
                self.got.append(m)
                self.retries = 0
                self._next(t)
            elif kind == "MISSION_ACK":
                self._finish(("ack", m.type))

    def _next(self, t):
        if len(self.got) == self.n:
            self.outbox.append(self.mav.mission_ack_encode(1, 1, 0, 0))
            self._finish()
        else:
            self._send(self.mav.mission_request_int_encode(1, 1, len(self.got), 0), t,
                       self.ITEM_TIMEOUT)

    def poll(self, t):
        if self.state in ("idle", "done", "failed") or t < self.deadline:
            return
        self.retries += 1
        if self.retries > self.RETRIES:
            self._finish("timeout")
        else:
            self._send(self.last, t, self.timeout)


def run_link(proto, gcs, rng, loss, t, on_step=None, dt=0.01, limit_s=120.0):
    """Step GCS <-> vehicle until the GCS finishes, dropping each packet with p = loss."""
    w = Wire(proto)
    w.gcs = gcs.mav
    end = t + limit_s
    while gcs.state not in ("done", "failed") and t < end:
        to_vehicle = [m.pack(gcs.mav) for m in gcs.outbox]
        gcs.outbox.clear()
        replies = []
        for b in to_vehicle:
            if rng.random() >= loss:
                for m in w.vehicle_parser.parse_buffer(b) or []:
                    replies += proto.handle(m, t)
        replies += proto.poll(t)
        for r in replies:
            b = r.pack(w.vehicle_packer)
            if rng.random() >= loss:
                for m in w.gcs_parser.parse_buffer(b) or []:
                    gcs.on_message(m, t)
        if on_step is not None:
            on_step()
        t += dt
        gcs.poll(t)
    return t


# --- upload and download -------------------------------------------------------------------
def test_200_items_upload_and_download_identical(proto, published):
    items = mission(200)
    gcs = SimGcs(mavlink.MAVLink(None, *GCS_ID))
    gcs.start_upload(items, 0.0)
    t = run_link(proto, gcs, random.Random(1), 0.0, 0.0)
    assert gcs.state == "done", gcs.error
    assert len(published) == 1 and len(published[0]) == 200
    assert proto.store.count == 200 and proto.store.current == 1
    assert all(isinstance(i, MissionItem) for i in proto.store.items)

    gcs.start_download(t)
    run_link(proto, gcs, random.Random(1), 0.0, t)
    assert gcs.state == "done", gcs.error
    assert len(gcs.got) == 200
    for got, want in zip(gcs.got, items):
        assert_item_matches(got, want)
    assert [m.current for m in gcs.got] == [0, 1] + [0] * 198
    assert proto.internal_errors == 0


def test_upload_sequence_is_count_request_item_ack(proto):
    w = Wire(proto)
    items = mission(3)
    r = w.count(3)
    req = only(r, "MISSION_REQUEST_INT")
    assert (req.target_system, req.target_component, req.seq, req.mission_type) == (255, 190, 0, 0)
    r = w.item(items[0])
    assert only(r, "MISSION_REQUEST_INT").seq == 1
    r = w.item(items[1])
    assert only(r, "MISSION_REQUEST_INT").seq == 2
    ack = only(w.item(items[2]), "MISSION_ACK")
    assert (ack.type, ack.target_system, ack.target_component) == (0, 255, 190)


def test_qgc_style_items_frame3_in_item_int_with_nan_yaw(proto):
    """QGC sends MISSION_ITEM_INT with frame GLOBAL_RELATIVE_ALT (3), degE7 and NaN yaw."""
    w = Wire(proto)
    items = [home_fields()] + [wp(i, 10.0, 10.0 * i, 0.0, frame=3) for i in (1, 2)]
    assert only(upload(w, items), "MISSION_ACK").type == 0
    held = proto.store.items
    assert [i.frame for i in held[1:]] == [6, 6]
    assert held[1].x == items[1][9] and held[1].y == items[1][10]
    assert math.isnan(held[1].param4)
    n, e, d = held[2].ned(HOME)
    assert n == pytest.approx(20.0, abs=0.02) and e == pytest.approx(0.0, abs=0.02)
    assert d == pytest.approx(10.0)


def test_legacy_mission_item_upload_and_legacy_download(proto):
    w = Wire(proto)
    assert only(w.count(3), "MISSION_REQUEST_INT").seq == 0
    lat0, lon0 = HOME.lat0, HOME.lon0
    w.legacy_item([0, 0, 16, 1, 1, 0, 0, 0, 0, lat0, lon0, 0.0, 0])
    lat, lon, _ = HOME.to_geodetic(30.0, -20.0)
    r = w.legacy_item([1, 3, 16, 0, 1, 2.0, 0.5, 0, 0, lat, lon, -12.5, 0])
    assert only(r, "MISSION_REQUEST_INT").seq == 2
    r = w.legacy_item([2, 2, 178, 0, 1, 1.0, 0.8, -1.0, 0, 0, 0, 0, 0])
    assert only(r, "MISSION_ACK").type == 0

    held = proto.store.items[1]
    assert held.frame == 6 and held.z == -12.5
    assert held.x == int(round(f32(lat) * 1e7)) and held.y == int(round(f32(lon) * 1e7))

    # legacy MISSION_REQUEST -> legacy MISSION_ITEM, float degrees, non-INT frame
    old = only(w.send(w.gcs.mission_request_encode(1, 1, 1, 0)), "MISSION_ITEM")
    assert old.frame == 3 and old.x == pytest.approx(lat, abs=1e-5)
    assert old.y == pytest.approx(lon, abs=1e-5) and old.z == -12.5
    home = only(w.send(w.gcs.mission_request_encode(1, 1, 0, 0)), "MISSION_ITEM")
    assert home.frame == 0 and home.x == pytest.approx(lat0, abs=1e-5)
    # MISSION_REQUEST_INT -> MISSION_ITEM_INT, INT frame
    new = only(w.send(w.gcs.mission_request_int_encode(1, 1, 1, 0)), "MISSION_ITEM_INT")
    assert new.frame == 6 and new.x == held.x
    # the current spec's reading: answer MISSION_REQUEST with MISSION_ITEM_INT
    proto.legacy_request_reply = "MISSION_ITEM_INT"
    assert types(w.send(w.gcs.mission_request_encode(1, 1, 1, 0))) == ["MISSION_ITEM_INT"]


def test_download_of_empty_mission_is_count_zero(proto):
    w = Wire(proto)
    c = only(w.send(w.gcs.mission_request_list_encode(1, 1, 0)), "MISSION_COUNT")
    assert (c.count, c.target_system, c.target_component, c.mission_type) == (0, 255, 190, 0)


def test_download_request_out_of_range_is_invalid_sequence(proto):
    w = Wire(proto)
    install(w, 4)
    ack = only(w.send(w.gcs.mission_request_int_encode(1, 1, 4, 0)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE


def test_download_is_served_from_its_snapshot(proto):
    """A mission swapped in mid-download does not leak into that download."""
    w, other = Wire(proto), Wire(proto, src=(254, 1))
    old = install(w, 4)
    assert only(w.send(w.gcs.mission_request_list_encode(1, 1, 0)), "MISSION_COUNT").count == 4
    assert only(upload(other, mission(6, random.Random(9))), "MISSION_ACK").type == 0
    assert proto.store.count == 6
    for seq in range(4):
        got = only(w.send(w.gcs.mission_request_int_encode(1, 1, seq, 0)), "MISSION_ITEM_INT")
        assert got.z == pytest.approx(old[seq].z) and got.x == old[seq].x
    w.send(w.gcs.mission_ack_encode(1, 1, 0, 0))      # end of download: snapshot dropped
    assert only(w.send(w.gcs.mission_request_list_encode(1, 1, 0)), "MISSION_COUNT").count == 6


def test_item0_is_home_whatever_it_says(proto):
    w = Wire(proto)
    items = mission(3)
    items[0] = [0, 11, 183, 0, 0, NAN, INF, 1.0, 2.0, 0, 0, 55.0, 0]   # anything at all
    assert only(upload(w, items), "MISSION_ACK").type == 0
    home = proto.store.items[0]
    assert home == proto.store.home_item()
    assert (home.frame, home.command, home.x) == (5, 16, int(round(HOME.lat0 * 1e7)))


def test_upload_of_zero_items_clears(proto, published):
    w = Wire(proto)
    install(w)
    assert only(w.count(0), "MISSION_ACK").type == 0
    assert proto.store.count == 0 and published[-1] == []


# --- sequence errors, retries, timeouts ------------------------------------------------------
def test_out_of_order_item_is_rerequested(proto):
    w = Wire(proto)
    items = mission(4)
    w.count(4, 0.0)
    assert only(w.item(items[0], 0.0), "MISSION_REQUEST_INT").seq == 1
    r = w.item(items[2], 0.0)                       # skipped ahead: dropped, 1 asked again
    assert only(r, "MISSION_REQUEST_INT").seq == 1
    assert len(proto.upload.items) == 1
    assert only(w.item(items[1], 0.01), "MISSION_REQUEST_INT").seq == 2
    # a stale duplicate right after our request is the echo of a duplicated request: quiet
    assert w.item(items[1], 0.02) == []
    # ... later it means the request was lost: ask again
    assert only(w.item(items[0], 0.2), "MISSION_REQUEST_INT").seq == 2
    assert only(w.item(items[2], 0.2), "MISSION_REQUEST_INT").seq == 3
    assert only(w.item(items[3], 0.2), "MISSION_ACK").type == 0
    assert proto.store.count == 4


def test_timeout_retries_then_cancel_leaves_old_mission(proto, published):
    w = Wire(proto)
    old = install(w, 5)
    calls = len(published)
    items = mission(6, random.Random(3))
    w.count(6, 10.0)
    w.item(items[0], 10.0)
    assert only(w.item(items[1], 10.0), "MISSION_REQUEST_INT").seq == 2
    assert w.poll(10.2) == []
    times = [10.25 + 0.25 * k for k in range(5)]
    for t in times:                                     # 5 retries, 250 ms apart
        assert only(w.poll(t), "MISSION_REQUEST_INT").seq == 2
        assert w.poll(t + 0.1) == []
    r = w.poll(times[-1] + 0.25)
    ack = only(r, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED and ack.target_system == 255
    assert "timeout" in only(r, "STATUSTEXT").text
    assert proto.upload is None and w.poll(20.0) == []
    assert proto.store.items is old and len(published) == calls
    # a late item finds the vehicle idle
    assert only(w.item(items[2], 20.0), "MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
    assert proto.store.items is old


def test_count_from_same_sender_restarts_upload(proto):
    w = Wire(proto)
    items = mission(5)
    w.count(3)
    w.item(items[0])
    assert only(w.count(5), "MISSION_REQUEST_INT").seq == 0     # restart, new count
    assert only(upload(w, items), "MISSION_ACK").type == 0
    assert proto.store.count == 5


def test_lost_final_ack_is_answered_again(proto, published):
    w = Wire(proto)
    items = mission(3)
    assert only(upload(w, items), "MISSION_ACK").type == 0
    assert only(w.item(items[2], 2.0), "MISSION_ACK").type == 0  # GCS resends the last item
    assert len(published) == 1


def test_gcs_cancel_leaves_old_mission(proto):
    w = Wire(proto)
    old = install(w, 4)
    items = mission(6, random.Random(4))
    w.count(6)
    w.item(items[0])
    w.item(items[1])
    assert w.send(w.gcs.mission_ack_encode(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0)) == []
    assert proto.upload is None and proto.store.items is old
    assert w.poll(100.0) == []


def test_other_sender_is_denied_during_an_upload(proto):
    w, other = Wire(proto), Wire(proto, src=(254, 1))
    items = mission(3)
    w.count(3)
    w.item(items[0])
    for r in (other.count(2), other.item(items[1]),
              other.send(other.gcs.mission_clear_all_encode(1, 1, 0))):
        ack = only(r, "MISSION_ACK")
        assert ack.type == mavlink.MAV_MISSION_DENIED and ack.target_system == 254
    assert only(w.item(items[1]), "MISSION_REQUEST_INT").seq == 2
    assert only(w.item(items[2]), "MISSION_ACK").type == 0


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_twenty_percent_loss_both_ways_still_completes(seed, published):
    """A 100-item upload then download through a link dropping 20% of the packets each way.
    The GCS retries a failed transaction (as a user would), at most 5 times; at no step does
    the vehicle hold anything but the old mission or the whole new one."""
    proto = MissionProtocol(None, MissionStore(home=HOME), on_new_mission=published.append)
    rng = random.Random(seed)
    gcs = SimGcs(mavlink.MAVLink(None, *GCS_ID))
    old = install(Wire(proto), 5)
    items = mission(100, random.Random(seed))

    def atomic():
        held = proto.store.items
        assert held is old or len(held) == 100

    t, attempts = 0.0, 0
    while attempts < 5:
        attempts += 1
        gcs.start_upload(items, t)
        t = run_link(proto, gcs, rng, 0.2, t, on_step=atomic)
        if gcs.state == "done":
            break
        t += 2.0
        proto.poll(t)
    assert gcs.state == "done", (attempts, gcs.error)
    assert len(published[-1]) == 100
    for held, want in zip(proto.store.items, items):
        assert_item_matches(held, want)

    for attempts in range(1, 6):
        gcs.start_download(t)
        t = run_link(proto, gcs, rng, 0.2, t)
        if gcs.state == "done":
            break
    assert gcs.state == "done", (attempts, gcs.error)
    for got, want in zip(gcs.got, items):
        assert_item_matches(got, want)
    assert len(gcs.got) == 100 and proto.internal_errors == 0


# --- validation --------------------------------------------------------------------------------
R = mavlink
LAT, LON, _ = HOME.to_geodetic(10.0, 10.0)


def legacy(**kw):
    fields = dict(seq=1, frame=3, command=16, current=0, autocontinue=1, p1=0.0, p2=0.0,
                  p3=0.0, p4=0.0, x=LAT, y=LON, z=-5.0)
    fields.update(kw)
    return ("legacy", [fields[k] for k in ("seq", "frame", "command", "current", "autocontinue",
                                           "p1", "p2", "p3", "p4", "x", "y", "z")] + [0])


def integer(**kw):
    fields = dict(zip(FIELDS, wp(1, 5.0, 10.0, 10.0, p=(0.0, 0.0, 0.0, 0.0))))
    fields.update(kw)
    return ("int", [fields[k] for k in FIELDS])


REFUSALS = {
    "positive altitude, relative frame": (integer(z=5.0), R.MAV_MISSION_INVALID_PARAM7),
    "positive altitude, legacy frame 3": (legacy(z=0.5), R.MAV_MISSION_INVALID_PARAM7),
    "above the surface, absolute frame": (integer(frame=5, z=1.0), R.MAV_MISSION_INVALID_PARAM7),
    "too deep": (integer(z=-150.0), R.MAV_MISSION_INVALID_PARAM7),
    "too deep, absolute frame": (integer(frame=5, z=-100.5), R.MAV_MISSION_INVALID_PARAM7),
    "NaN z": (integer(z=NAN), R.MAV_MISSION_INVALID_PARAM7),
    "NaN latitude (legacy)": (legacy(x=NAN), R.MAV_MISSION_INVALID_PARAM5_X),
    "NaN longitude (legacy)": (legacy(y=NAN), R.MAV_MISSION_INVALID_PARAM6_Y),
    "inf latitude (legacy)": (legacy(x=INF), R.MAV_MISSION_INVALID_PARAM5_X),
    "latitude beyond 90": (integer(x=950_000_000), R.MAV_MISSION_INVALID_PARAM5_X),
    "longitude beyond 180 (legacy)": (legacy(y=181.0), R.MAV_MISSION_INVALID_PARAM6_Y),
    "NaN param1": (integer(param1=NAN), R.MAV_MISSION_INVALID_PARAM1),
    "inf param4": (integer(param4=INF), R.MAV_MISSION_INVALID_PARAM4),
    "NaN param3": (integer(param3=NAN), R.MAV_MISSION_INVALID_PARAM3),
    "negative hold time": (integer(param1=-1.0), R.MAV_MISSION_INVALID_PARAM1),
    "NaN yaw rate": (integer(command=115, frame=2, param1=90.0, param2=NAN),
                     R.MAV_MISSION_INVALID_PARAM2),
    "yaw direction 2": (integer(command=115, frame=2, param1=90.0, param3=2.0),
                        R.MAV_MISSION_INVALID_PARAM3),
    "NaN delay (legacy)": (legacy(command=112, frame=2, p1=NAN, x=0.0, y=0.0, z=0.0),
                           R.MAV_MISSION_INVALID_PARAM1),
    "LOCAL_NED frame": (integer(frame=1), R.MAV_MISSION_UNSUPPORTED_FRAME),
    "terrain frame": (integer(frame=11), R.MAV_MISSION_UNSUPPORTED_FRAME),
    "unknown frame 200": (integer(frame=200), R.MAV_MISSION_UNSUPPORTED_FRAME),
    "waypoint without a position frame": (integer(frame=2), R.MAV_MISSION_UNSUPPORTED_FRAME),
    "takeoff": (integer(command=22), R.MAV_MISSION_UNSUPPORTED),
    "do_set_servo": (integer(command=183, frame=2), R.MAV_MISSION_UNSUPPORTED),
    "do_set_home (not in the default set)": (integer(command=179), R.MAV_MISSION_UNSUPPORTED),
}


@pytest.mark.parametrize("name", list(REFUSALS))
def test_refusal_gives_result_and_keeps_old_mission(name, proto, published):
    (kind, fields), result = REFUSALS[name]
    w = Wire(proto)
    old = install(w, 4)
    calls = len(published)
    w.count(3)
    w.item(home_fields())
    r = w.legacy_item(fields[:12]) if kind == "legacy" else w.item(fields)
    ack = only(r, "MISSION_ACK")
    assert ack.type == result, (name, ack.type)
    assert (ack.target_system, ack.target_component, ack.mission_type) == (255, 190, 0)
    assert "STATUSTEXT" in types(r)
    assert proto.upload is None and proto.store.items is old and len(published) == calls
    # the upload is over: the next item is not taken
    assert only(w.item(wp(2)), "MISSION_ACK").type == R.MAV_MISSION_ERROR
    assert proto.store.items is old


@pytest.mark.parametrize("count", [65535, 1001])
def test_count_beyond_max_items_is_no_space(count, proto):
    w = Wire(proto)
    old = install(w, 4)
    assert only(w.count(count), "MISSION_ACK").type == R.MAV_MISSION_NO_SPACE
    assert proto.upload is None and proto.store.items is old
    assert types(w.count(1000)) == ["MISSION_REQUEST_INT"]      # the limit itself fits


ACCEPTABLE = {
    "NaN yaw on a waypoint": integer(param4=NAN),
    "at the surface": integer(z=0.0),
    "exactly max depth": integer(z=-100.0),
    "absolute frame at 40 m": integer(frame=5, z=-40.0),
    "surface (LAND) whatever z says": integer(command=21, z=3.0, param4=NAN),
    "RTL": integer(command=20, frame=2, x=0, y=0, z=0.0),
    "change speed, MAVProxy frame 0": integer(command=178, frame=0, param1=1.0, param2=0.5,
                                              param3=-1.0, x=0, y=0, z=0.0),
    "loiter time, NaN xtrack": integer(command=19, param1=30.0, param4=NAN),
    "legacy yaw in frame MISSION": legacy(command=115, frame=2, p1=180.0, p2=5.0, p3=-1.0,
                                          x=0.0, y=0.0, z=0.0),
}


@pytest.mark.parametrize("name", list(ACCEPTABLE))
def test_acceptable_items(name, proto):
    kind, fields = ACCEPTABLE[name]
    w = Wire(proto)
    w.count(2)
    w.item(home_fields())
    r = w.legacy_item(fields[:12]) if kind == "legacy" else w.item(fields)
    assert only(r, "MISSION_ACK").type == 0, name
    assert proto.store.count == 2


def test_supported_commands_can_be_extended():
    proto = MissionProtocol(None, MissionStore(home=HOME),
                            supported_commands={16, 179})
    w = Wire(proto)
    w.count(2)
    w.item(home_fields())
    assert only(w.item(integer(command=179, param1=1.0)[1]), "MISSION_ACK").type == 0


# --- other operations --------------------------------------------------------------------------
def test_clear_all(proto, published):
    w = Wire(proto)
    install(w, 5)
    ack = only(w.send(w.gcs.mission_clear_all_encode(1, 1, 0)), "MISSION_ACK")
    assert (ack.type, ack.target_system, ack.mission_type) == (0, 255, 0)
    assert proto.store.count == 0 and published[-1] == []
    assert only(w.send(w.gcs.mission_request_list_encode(1, 1, 0)), "MISSION_COUNT").count == 0
    cur = proto.mission_current()
    assert cur.total == 65535 and cur.mission_state == R.MISSION_STATE_NO_MISSION
    install(w, 3)
    ack = only(w.send(w.gcs.mission_clear_all_encode(1, 1, R.MAV_MISSION_TYPE_ALL)),
               "MISSION_ACK")
    assert ack.type == 0 and ack.mission_type == R.MAV_MISSION_TYPE_ALL
    assert proto.store.count == 0


def test_clear_by_the_uploader_ends_its_upload(proto):
    w = Wire(proto)
    w.count(3)
    w.item(home_fields())
    assert only(w.send(w.gcs.mission_clear_all_encode(1, 1, 0)), "MISSION_ACK").type == 0
    assert proto.upload is None and w.poll(5.0) == []


def test_set_current_reached_and_mission_current(proto):
    w = Wire(proto)
    install(w, 6)
    cur = proto.mission_current()
    assert (cur.seq, cur.total, cur.mission_state) == (1, 5, R.MISSION_STATE_NOT_STARTED)

    cur = only(w.send(w.gcs.mission_set_current_encode(1, 1, 3)), "MISSION_CURRENT")
    assert cur.seq == 3 and proto.store.current == 3

    r = w.send(w.gcs.mission_set_current_encode(1, 1, 6))        # out of range
    assert "refused" in only(r, "STATUSTEXT").text
    assert only(r, "MISSION_CURRENT").seq == 3 and proto.store.current == 3

    cur = only(w.send(w.gcs.mission_set_current_encode(1, 1, 0)), "MISSION_CURRENT")
    assert cur.seq == 0 and proto.store.current == 1            # home: restart at item 1
    assert only(proto.set_current(5), "MISSION_CURRENT").seq == 5  # the runtime's path
    assert proto.can_set_current(5) and not proto.can_set_current(6)

    reached = only(w.down(proto.reached(2)), "MISSION_ITEM_REACHED")
    assert reached.seq == 2
    assert proto.reached(6) == [] and proto.reached(-1) == []
    got = only(w.send(w.gcs.mission_request_int_encode(1, 1, 5, 0)), "MISSION_ITEM_INT")
    assert got.current == 1
    proto.store.state, proto.store.mission_mode = R.MISSION_STATE_ACTIVE, 1
    cur = w.down([proto.mission_current()])[0]
    assert (cur.mission_state, cur.mission_mode) == (R.MISSION_STATE_ACTIVE, 1)


def test_set_current_without_mission_is_refused(proto):
    r = proto.set_current(0)
    assert types(r) == ["STATUSTEXT", "MISSION_CURRENT"] and proto.store.current == 0


@pytest.mark.parametrize("mission_type", [1, 2])
def test_fence_and_rally_are_unsupported(mission_type, proto):
    w = Wire(proto)
    old = install(w, 3)
    sends = [w.gcs.mission_count_encode(1, 1, 3, mission_type),
             w.gcs.mission_request_list_encode(1, 1, mission_type),
             w.gcs.mission_request_int_encode(1, 1, 0, mission_type),
             w.gcs.mission_clear_all_encode(1, 1, mission_type),
             w.gcs.mission_item_int_encode(1, 1, *wp(0)[:-1], mission_type)]
    for msg in sends:
        ack = only(w.send(msg), "MISSION_ACK")
        assert (ack.type, ack.mission_type) == (R.MAV_MISSION_UNSUPPORTED, mission_type)
    assert proto.store.items is old and proto.upload is None


def test_guided_item_and_partial_lists_are_unsupported(proto):
    w = Wire(proto)
    assert only(w.item(wp(0, current=2)), "MISSION_ACK").type == R.MAV_MISSION_UNSUPPORTED
    for msg in (w.gcs.mission_write_partial_list_encode(1, 1, 0, 2, 0),
                w.gcs.mission_request_partial_list_encode(1, 1, 0, 2, 0)):
        assert only(w.send(msg), "MISSION_ACK").type == R.MAV_MISSION_UNSUPPORTED


def test_messages_for_another_target_are_ignored(proto):
    w = Wire(proto)
    old = install(w, 3)
    for target in ((2, 1), (1, 5), (7, 7)):
        assert w.count(3, target=target) == []
        assert w.item(wp(0), target=target) == []
        assert w.send(w.gcs.mission_clear_all_encode(*target, 0)) == []
        assert w.send(w.gcs.mission_request_list_encode(*target, 0)) == []
        assert w.send(w.gcs.mission_set_current_encode(*target, 2)) == []
    assert proto.upload is None and proto.store.items is old and proto.store.current == 1
    assert types(w.count(3, target=(0, 0))) == ["MISSION_REQUEST_INT"]   # broadcast is taken
    # our own messages looped back are not
    self_wire = Wire(proto, src=(1, 1))
    assert self_wire.send(self_wire.gcs.mission_request_list_encode(1, 1, 0)) == []


def test_item_helpers():
    item = build_item(mavlink.MAVLink_mission_item_int_message(
        1, 1, *wp(1, 25.0, 100.0, -50.0)), legacy=False)
    n, e, d = item.ned(HOME)
    assert (n, e, d) == (pytest.approx(100.0, abs=0.02), pytest.approx(-50.0, abs=0.02), 25.0)
    assert item.has_position and item.depth_m() == 25.0
    with pytest.raises(Refused) as exc:
        build_item(mavlink.MAVLink_mission_item_int_message(1, 1, *wp(1, 120.0)), legacy=False)
    assert exc.value.result == mavlink.MAV_MISSION_INVALID_PARAM7


# --- robustness -------------------------------------------------------------------------------
def test_random_bytes_never_raise(proto):
    w = Wire(proto)
    old = install(w, 4)
    rng = random.Random(5)
    good = [m.pack(w.gcs) for m in (w.gcs.mission_count_encode(1, 1, 3, 0),
                                    w.gcs.mission_item_int_encode(1, 1, *wp(1)),
                                    w.gcs.mission_request_list_encode(1, 1, 0))]
    t = 0.0
    for _ in range(400):
        if rng.random() < 0.5:
            data = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
        else:                                     # a real packet, a few bits flipped
            data = bytearray(rng.choice(good))
            for _ in range(rng.randint(1, 3)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            data = bytes(data)
        for m in w.vehicle_parser.parse_buffer(data) or []:
            w.down(proto.handle(m, t))
        w.down(proto.poll(t))
        t += 0.05
    assert proto.internal_errors == 0
    assert proto.store.items is old


def _random_message(rng, gcs):
    tgt = rng.choice([(1, 1), (1, 1), (1, 1), (0, 0), (2, 1), (1, 9)])
    mt = rng.choice([0, 0, 0, 0, 1, 2, 255, rng.randrange(256)])
    seq = rng.choice([0, 1, 2, 3, rng.randrange(65536)])

    def f():
        return rng.choice([0.0, -5.0, 3.0, NAN, INF, -INF, rng.uniform(-1e6, 1e6), 1e38])

    def i32():
        return rng.choice([0, LAT_E7, LON_E7, rng.randrange(-2 ** 31, 2 ** 31)])

    kind = rng.randrange(10)
    if kind == 0:
        return gcs.mission_count_encode(*tgt, rng.choice([0, 1, 3, 4, 1000, 1001, 65535]), mt)
    if kind in (1, 2):
        return gcs.mission_item_int_encode(*tgt, seq, rng.randrange(256),
                                           rng.choice([16, 17, 19, 20, 21, 112, 115, 178,
                                                       rng.randrange(65536)]),
                                           rng.randrange(256), rng.randrange(256),
                                           f(), f(), f(), f(), i32(), i32(), f(), mt)
    if kind == 3:
        return gcs.mission_item_encode(*tgt, seq, rng.randrange(256), rng.randrange(65536),
                                       rng.randrange(4), 1, f(), f(), f(), f(), f(), f(), f(),
                                       mt)
    if kind == 4:
        return gcs.mission_request_int_encode(*tgt, seq, mt)
    if kind == 5:
        return gcs.mission_request_encode(*tgt, seq, mt)
    if kind == 6:
        return gcs.mission_request_list_encode(*tgt, mt)
    if kind == 7:
        return gcs.mission_ack_encode(*tgt, rng.randrange(256), mt)
    if kind == 8:
        return gcs.mission_set_current_encode(*tgt, seq)
    return gcs.mission_clear_all_encode(*tgt, mt)


LAT_E7, LON_E7 = int(round(LAT * 1e7)), int(round(LON * 1e7))


def test_random_wrong_messages_never_raise(proto, published):
    """Seeded storms of well-formed mission messages with wrong fields, from two senders, in
    any order: nothing raises, every answer packs, and the held mission is always a whole
    validated mission (only ever replaced by a complete upload)."""
    rng = random.Random(7)
    wires = [Wire(proto), Wire(proto, src=(254, 1))]
    t = 0.0
    for _ in range(3000):
        w = rng.choice(wires)
        for m in w.up(_random_message(rng, w.gcs)):
            w.down(proto.handle(m, t))          # down() packs every reply
        w.down(proto.poll(t))
        held = proto.store.items
        assert [i.seq for i in held] == list(range(len(held)))
        if held:
            assert held[0] == proto.store.home_item()
        assert 0 <= proto.store.current <= max(len(held) - 1, 0)
        t += rng.choice([0.0, 0.01, 0.3])
    assert proto.internal_errors == 0
    for items in published:                      # every published mission is all valid
        for item in items[1:]:
            assert item.command in proto.supported_commands
            if item.has_position:
                assert 0.0 <= item.depth_m() <= proto.max_depth_m or item.command == 21


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seq=st.integers(0, 65535), frame=st.integers(0, 255), command=st.integers(0, 65535),
       params=st.lists(st.floats(width=32), min_size=7, max_size=7),
       x=st.integers(-2 ** 31, 2 ** 31 - 1), y=st.integers(-2 ** 31, 2 ** 31 - 1),
       legacy_item=st.booleans())
def test_build_item_accepts_or_refuses_with_a_result(seq, frame, command, params, x, y,
                                                     legacy_item):
    if legacy_item:
        msg = mavlink.MAVLink_mission_item_message(1, 1, seq, frame, command, 0, 1, *params[:4],
                                                   params[4], params[5], params[6], 0)
    else:
        msg = mavlink.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1,
                                                       *params[:4], x, y, params[6], 0)
    try:
        item = build_item(msg, legacy_item)
    except Refused as refusal:
        assert refusal.result in mavlink.enums["MAV_MISSION_RESULT"] and refusal.result != 0
        return
    assert isinstance(item, MissionItem)
    if seq != 0:
        assert math.isfinite(item.z)
        assert all(math.isfinite(p) or (math.isnan(p) and i == 3)
                   for i, p in enumerate(item.params()))


def test_the_cores_mavlink_numbers_are_common_xmls():
    """autopilot/core/mission_items.py writes out the MAVLink numbers it needs (the core has no
    pymavlink): they must be the dialect's."""
    from autopilot.core import mission_items as core
    pairs = {"FRAME_MISSION": "MAV_FRAME_MISSION", "FRAME_GLOBAL_INT": "MAV_FRAME_GLOBAL_INT",
             "FRAME_GLOBAL_RELATIVE_ALT_INT": "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
             "MISSION_TYPE_MISSION": "MAV_MISSION_TYPE_MISSION",
             "MISSION_STATE_NO_MISSION": "MISSION_STATE_NO_MISSION",
             "MISSION_STATE_NOT_STARTED": "MISSION_STATE_NOT_STARTED",
             "CMD_NAV_WAYPOINT": "MAV_CMD_NAV_WAYPOINT",
             "CMD_NAV_LOITER_UNLIM": "MAV_CMD_NAV_LOITER_UNLIM",
             "CMD_NAV_LOITER_TIME": "MAV_CMD_NAV_LOITER_TIME", "CMD_NAV_LAND": "MAV_CMD_NAV_LAND",
             "CMD_DO_SET_HOME": "MAV_CMD_DO_SET_HOME"}
    assert {ours: getattr(core, ours) for ours in pairs} == \
        {ours: getattr(mavlink, theirs) for ours, theirs in pairs.items()}
