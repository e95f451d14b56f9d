"""The vehicle side of the MAVLink mission protocol (mavlink.io "Mission Protocol"), DESIGN 3.

A pure state machine: no socket, no clock. `MissionProtocol.handle(msg, now_s)` takes a parsed
pymavlink message and returns the messages to send (encoded, not packed); `poll(now_s)` runs
the timeouts. The runtime packs and sends them through the ground-station link.

Protocol choices (sources: mavlink.io/en/services/mission.html, "the spec"; ArduPilot
libraries/GCS_MAVLink/MissionItemProtocol.cpp and GCS_Common.cpp, "ArduPilot"; QGroundControl
src/MissionManager/PlanManager.cc, "QGC"):

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) -> MISSION_ITEM_INT(0) -> ... ->
  MISSION_ACK(ACCEPTED). The vehicle always requests with MISSION_REQUEST_INT (the spec; QGC
  answers both kinds with MISSION_ITEM_INT). A legacy MISSION_ITEM (float lat/lon) is accepted
  and converted (the spec: "implementations must also support MISSION_ITEM").
- The new mission is built on the side and swapped in only when the last item is accepted:
  a refusal, a cancel or a timeout leaves the held mission untouched (the spec: "A new mission
  should be fully uploaded and accepted before the old mission is replaced"; ArduPilot is not
  atomic here, this module is).
- Timeouts: the vehicle waits `item_timeout_s` = 0.25 s for each item (the spec's "Timeout
  (mission items): 250 ms"), re-requests it up to `max_retries` = 5 times (the spec's
  "Retries (max): 5"), then gives up with MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED), as
  ArduPilot does on its upload timeout, plus a STATUSTEXT. The item timeout must stay below
  QGC's 1500 ms wait for the next request: QGC never resends an item, it relies on the
  vehicle re-requesting, and fails the upload when no request comes within 1.5 s.
- Out-of-order item: dropped and the expected item re-requested (the spec). A stale duplicate
  (seq below the expected one) is the echo of our own duplicate request; it triggers a
  re-request only if the outstanding request is older than half the item timeout, which keeps
  one duplicated request from doubling every later item.
- Lost final ACK: a repeat of the last item from the same sender right after completion is
  answered with ACCEPTED again (the sender resends because it never saw the ACK).
- A transfer belongs to its sender: (system id, component id, UDP address) of the message that
  started it (the address from the link's ``msg.source_addr``; None without one). Nothing from
  another sender restarts it, holds it open or ends it: its MISSION_COUNT, items and clear get
  MAV_MISSION_DENIED (ArduPilot: the uploader holds a mutex over the mission), its MISSION_ACK
  ends only its own download.
- The owner's new MISSION_COUNT restarts the upload (ArduPilot; it is also a GCS's retry when
  our MISSION_REQUEST_INT(0) was lost), but only an item is progress: a COUNT repeated before
  any item keeps the retry budget and the time of the last progress, so a sender that only
  ever sends MISSION_COUNT holds the upload (max_retries + 1) item timeouts at most, then it
  ends with MISSION_ACK(OPERATION_CANCELLED).
- A stalled upload gives way: another sender's MISSION_COUNT takes over an upload whose owner
  has sent no item for ``item_timeout_s`` (we are re-requesting), or none yet for
  ``first_item_grace_s`` = 50 ms after its start (a GCS answers MISSION_REQUEST_INT(0) within a
  round trip; no grace at all for a sender whose last upload ended without one item: the last
  16 such senders are remembered). The old owner gets MISSION_ACK(OPERATION_CANCELLED). Without this a stray
  MISSION_COUNT every 0.5 s (an abandoned script, a second GCS) kept the vehicle busy and the
  real GCS's uploads were DENIED; ArduPilot's only escape is its 8 s upload timeout.
- A MISSION_ACK with an error from the uploader cancels the upload (the spec, "Canceling
  Operations"); no reply.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT (item 0, home, included; 0 for an empty
  mission); MISSION_REQUEST_INT(n) -> MISSION_ITEM_INT(n); a seq out of range ->
  MISSION_ACK(INVALID_SEQUENCE) (ArduPilot). Each requester is served from the mission as it
  was at its MISSION_REQUEST_LIST, so a download never mixes two missions. Downloads are
  served during an upload (the new mission is on the side; ArduPilot denies them instead).
  A download ends with the requester's MISSION_ACK or ``download_timeout_s`` = 5 s after its
  last request (its snapshot dropped); at most 8 are held, the oldest dropped first.
- Legacy MISSION_REQUEST is answered with a legacy MISSION_ITEM (float lat/lon, the non-INT
  frame), as ArduPilot does and as clients that still send MISSION_REQUEST (dronekit, old
  pymavlink scripts) expect. The current spec text says to answer with MISSION_ITEM_INT;
  `legacy_request_reply="MISSION_ITEM_INT"` does that.
- Item 0 is home and is not flown (ArduPilot). On upload it is stored without validation,
  whatever it says; on completion it is replaced by the vehicle's home (the store's
  HomeFrame) when one is known, so a download reports the real home in item 0 (ArduPilot;
  QGC reads item 0 as the home position of an ArduPilot vehicle).
- mission_type: only MAV_MISSION_TYPE_MISSION is held. MISSION_COUNT, MISSION_REQUEST_LIST,
  MISSION_REQUEST(_INT), items and MISSION_CLEAR_ALL for FENCE or RALLY get
  MISSION_ACK(MAV_MISSION_UNSUPPORTED) with the mission_type echoed (ArduPilot's answer when it
  has no handler for a type; the spec keeps the types independent, so nothing else changes).
  MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL clears the mission.
- Clear: MISSION_CLEAR_ALL -> MISSION_ACK(ACCEPTED), mission emptied, `on_new_mission([])`.
  MISSION_COUNT 0 is the same (the spec: "Uploading an empty mission ... has the same effect
  as clearing").
- Set current: MISSION_SET_CURRENT(seq) -> MISSION_CURRENT. seq 0 (home) restarts the mission
  at item 1 and the reply carries the requested seq (ArduPilot: GCSs use the echoed seq as the
  acknowledgement). An out-of-range seq, or a mission holding only home, is refused with a
  STATUSTEXT (the spec: "On failure, the Drone must broadcast a STATUSTEXT") followed by the
  unchanged MISSION_CURRENT.
- MISSION_CURRENT.total excludes home; UINT16_MAX when no mission is held (common.xml).
- Guided-mode items (MISSION_ITEM_INT with current = 2 or 3, ArduPilot's "fly to" extension)
  get MAV_MISSION_UNSUPPORTED: reposition goes through the command protocol.
- Partial lists (MISSION_WRITE_PARTIAL_LIST, MISSION_REQUEST_PARTIAL_LIST), not part of the
  standard service, get MAV_MISSION_UNSUPPORTED.
- pymavlink 2.4.50's common dialect has no opaque_id / mission_id fields, so plan-change
  detection ids are not sent.

Each item is decoded and validated by autopilot/mavlink/mission_codec.py (the rules there).
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Callable

from autopilot.core.mission_items import (
    DEG_E7, MISSION_TYPE_MISSION, MissionItem, MissionStore)
from autopilot.mavlink.gcs_link import addressed_to
from autopilot.mavlink.mission_codec import (
    ACCEPTED, CANCELLED, DEFAULT_COMMANDS, DENIED, ERROR, GLOBAL_FRAMES, INVALID_SEQUENCE,
    MISSION_TYPE_ALL, NO_SPACE, TO_LEGACY_FRAME, UINT16_MAX, UNSUPPORTED, Refused, build_item)
from autopilot.protocol.mavlink_dialect import mavlink

log = logging.getLogger(__name__)


@dataclass
class _Upload:
    partner: tuple            # (sysid, compid, address)
    count: int
    items: list = field(default_factory=list)
    last_request_s: float = 0.0
    retries: int = 0
    progress_s: float = 0.0   # the start, then the last item accepted

    @property
    def expected(self) -> int:
        return len(self.items)


class MissionProtocol:
    """The vehicle's mission service. See the module docstring for the protocol choices.

    `on_new_mission(items)` is called with the whole new mission (item 0 = home included, so
    indices are seqs) when an upload completes, on MISSION_CLEAR_ALL and on an upload of 0
    items (with []). `internal_errors` counts exceptions caught in handle(): it should stay 0.
    """

    MAX_DOWNLOAD_SNAPSHOTS = 8

    def __init__(self, mav=None, store: MissionStore | None = None, sysid: int = 1,
                 compid: int = 1, max_items: int = 1000, max_depth_m: float = 100.0,
                 supported_commands=DEFAULT_COMMANDS, item_timeout_s: float = 0.25,
                 max_retries: int = 5, first_item_grace_s: float = 0.05,
                 download_timeout_s: float = 5.0,
                 on_new_mission: Callable[[list], None] | None = None,
                 legacy_request_reply: str = "MISSION_ITEM"):
        if legacy_request_reply not in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            raise ValueError("legacy_request_reply: MISSION_ITEM or MISSION_ITEM_INT")
        self.mav = mav if mav is not None else mavlink.MAVLink(None, sysid, compid)
        self.store = store if store is not None else MissionStore()
        self.sysid, self.compid = sysid, compid
        self.max_items = max_items
        self.max_depth_m = max_depth_m
        self.supported_commands = frozenset(supported_commands)
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self.first_item_grace_s = first_item_grace_s
        self.download_timeout_s = download_timeout_s
        self.on_new_mission = on_new_mission
        self.legacy_request_reply = legacy_request_reply
        self.upload: _Upload | None = None
        self._completed: tuple[tuple, int] | None = None   # (partner, last seq)
        self._snapshots: dict[tuple, tuple] = {}           # sender -> (items, last request s)
        self._silent: dict[tuple, None] = {}   # senders whose last upload ended with no item
        self.internal_errors = 0
        self.save_errors = 0
        self.last_error: Exception | None = None
        self._handlers = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": lambda m, t: self._on_item(m, t, legacy=False),
            "MISSION_ITEM": lambda m, t: self._on_item(m, t, legacy=True),
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": lambda m, t: self._on_request(m, t, legacy=False),
            "MISSION_REQUEST": lambda m, t: self._on_request(m, t, legacy=True),
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": lambda m, t: self.set_current(m.seq),
            "MISSION_WRITE_PARTIAL_LIST": self._on_partial,
            "MISSION_REQUEST_PARTIAL_LIST": self._on_partial,
        }

    def revalidate(self) -> str | None:
        """Check the held mission (restored from ``--state``) as an upload is checked; one
        refused item drops the whole mission from memory (the file stays until the next
        upload replaces it). The reason, or None when it holds."""
        for item in self.store.items[1:]:
            try:
                build_item(SimpleNamespace(**dataclasses.asdict(item)), False,
                           supported_commands=self.supported_commands,
                           max_depth_m=self.max_depth_m, surface_alt_m=self.store.surface_alt_m)
            except Refused as exc:
                self.store.replace([], save=False)
                return f"saved mission item {item.seq}: {exc.reason}; mission not loaded"
        return None

    # --- entry points ---------------------------------------------------------------------
    def handle(self, msg, now_s: float) -> list:
        """Outgoing messages (encoded, not packed) in answer to one incoming message."""
        try:
            handler = self._handlers.get(msg.get_type())
            if handler is None or not self._for_us(msg):
                return []
            return handler(msg, now_s)
        except Exception as exc:    # a malformed message must never stop the vehicle loop
            self.internal_errors += 1
            self.last_error = exc
            log.exception("mission protocol: %s", exc)
            return []

    def poll(self, now_s: float) -> list:
        """Upload timeouts: re-request the missing item; after max_retries, cancel. Downloads
        silent for download_timeout_s end."""
        self._expire_downloads(now_s)
        up = self.upload
        if up is None or now_s - up.last_request_s < self.item_timeout_s:
            return []
        if up.retries < self.max_retries:
            up.retries += 1
            up.last_request_s = now_s
            return [self._request(up)]
        self.upload = None
        self._ended(up)
        return [self._ack(up.partner, CANCELLED),
                self._text(mavlink.MAV_SEVERITY_WARNING,
                           f"Mission upload timeout at item {up.expected}")]

    def can_set_current(self, seq: int) -> bool:
        return self.store.can_set_current(seq)

    def set_current(self, seq: int) -> list:
        """MISSION_SET_CURRENT / MAV_CMD_DO_SET_MISSION_CURRENT: -> MISSION_CURRENT."""
        if not self.store.set_current(seq):
            n = self.store.count
            why = "no mission" if n <= 1 else f"seq {seq} not in 0..{n - 1}"
            return [self._text(mavlink.MAV_SEVERITY_WARNING, f"Set current refused: {why}"),
                    self.mission_current()]
        return [self.current_message(seq)]

    def current_message(self, seq: int):
        """MISSION_CURRENT naming ``seq`` as asked (ArduPilot echoes the request: GCSs take it
        as the acknowledgement), the store's current having been set to it."""
        reply = self.mission_current()
        reply.seq = int(seq)
        return reply

    def reached(self, seq: int) -> list:
        if not 0 <= seq < self.store.count:
            return []
        return [self.mav.mission_item_reached_encode(int(seq))]

    def mission_current(self):
        n = self.store.count
        total = n - 1 if n > 1 else UINT16_MAX
        return self.mav.mission_current_encode(self.store.current, total,
                                               self.store.mission_state(),
                                               self.store.mission_mode)

    # --- helpers --------------------------------------------------------------------------
    def _for_us(self, msg) -> bool:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src == (self.sysid, self.compid):
            return False                           # our own message looped back
        return addressed_to(msg, self.sysid, self.compid)

    @staticmethod
    def _sender(msg) -> tuple:
        """Who a transfer belongs to: (sysid, compid, UDP address or None)."""
        return (msg.get_srcSystem(), msg.get_srcComponent(), getattr(msg, "source_addr", None))

    def _expire_downloads(self, now_s: float) -> None:
        for sender in [s for s, (_, t) in self._snapshots.items()
                       if now_s - t > self.download_timeout_s]:
            del self._snapshots[sender]

    def _stalled(self, up: _Upload, now_s: float) -> bool:
        """May another sender take this upload over (the module docstring)?"""
        if up.expected > 0:
            return now_s - up.progress_s > self.item_timeout_s
        return up.partner in self._silent or now_s - up.progress_s > self.first_item_grace_s

    def _ended(self, up: _Upload) -> None:
        """An upload timed out or was taken over: remember a sender that never sent an item."""
        if up.expected == 0:
            self._silent[up.partner] = None
            while len(self._silent) > 16:
                self._silent.pop(next(iter(self._silent)))

    def _ack(self, to, result: int, mission_type: int = MISSION_TYPE_MISSION):
        return self.mav.mission_ack_encode(to[0], to[1], result, mission_type)

    def _text(self, severity: int, text: str):
        return self.mav.statustext_encode(severity, text.encode()[:50])

    def _request(self, up: _Upload):
        return self.mav.mission_request_int_encode(up.partner[0], up.partner[1], up.expected,
                                                   MISSION_TYPE_MISSION)

    def _publish(self, items: list) -> None:
        if self.on_new_mission is None:
            return
        try:
            self.on_new_mission(items)
        except Exception as exc:
            self.internal_errors += 1
            self.last_error = exc
            log.exception("on_new_mission: %s", exc)

    def _swap(self, items: list) -> str | None:
        """Hold ``items``; the reason when they could not be saved (the old mission stays)."""
        try:
            self.store.replace(items)
        except OSError as exc:
            self.save_errors += 1
            log.error("saving the mission failed: %s", exc)
            return f"Mission not saved: {exc.strerror or exc}"
        self._publish(list(self.store.items))
        return None

    def _swap_ack(self, sender, items: list, mission_type: int = MISSION_TYPE_MISSION) -> list:
        """MISSION_ACK(ACCEPTED) once held and saved; MAV_MISSION_ERROR and a STATUSTEXT ERROR
        when the save failed (ArduPilot answers a failed storage write with MAV_MISSION_ERROR)."""
        failed = self._swap(items)
        if failed is None:
            return [self._ack(sender, ACCEPTED, mission_type)]
        return [self._ack(sender, ERROR, mission_type),
                self._text(mavlink.MAV_SEVERITY_ERROR, failed)]

    # --- upload ---------------------------------------------------------------------------
    def _on_count(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        mission_type = msg.mission_type
        if mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, mission_type)]
        out, up = [], self.upload
        if up is not None and up.partner != sender:
            if not self._stalled(up, now_s):
                return [self._ack(sender, DENIED)]
            out.append(self._ack(up.partner, CANCELLED))   # a stalled upload gives way
            self._ended(up)
            up = None
        self.upload = None                         # the owner restarts, or a new upload
        self._completed = None
        if msg.count > self.max_items:
            return out + [self._ack(sender, NO_SPACE),
                          self._text(mavlink.MAV_SEVERITY_WARNING,
                                     f"Only {self.max_items} mission items are supported")]
        if msg.count == 0:
            return out + self._swap_ack(sender, [])
        fresh = _Upload(sender, int(msg.count), last_request_s=now_s, progress_s=now_s)
        if up is not None and up.expected == 0:    # the owner's COUNT again before any item:
            fresh.retries, fresh.progress_s = up.retries, up.progress_s        # no progress
            fresh.last_request_s = up.last_request_s
        self.upload = fresh
        return out + [self._request(fresh)]

    def _on_item(self, msg, now_s: float, legacy: bool) -> list:
        sender = self._sender(msg)
        mission_type = msg.mission_type
        if mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, mission_type)]
        if msg.current in (2, 3):                  # ArduPilot guided / change-alt item
            return [self._ack(sender, UNSUPPORTED)]
        up = self.upload
        if up is None:
            if self._completed == (sender, msg.seq):
                return [self._ack(sender, ACCEPTED)]   # our final ACK was lost
            return [self._ack(sender, ERROR)]      # not receiving (ArduPilot)
        if sender != up.partner:
            return [self._ack(sender, DENIED)]
        if msg.seq != up.expected:
            stale = msg.seq < up.expected
            if stale and now_s - up.last_request_s < 0.5 * self.item_timeout_s:
                return []
            up.last_request_s = now_s
            return [self._request(up)]
        try:
            item = build_item(msg, legacy, supported_commands=self.supported_commands,
                              max_depth_m=self.max_depth_m,
                              surface_alt_m=self.store.surface_alt_m)
        except Refused as refusal:
            self.upload = None
            return [self._ack(sender, refusal.result),
                    self._text(mavlink.MAV_SEVERITY_WARNING,
                               f"Item {msg.seq}: {refusal.reason}")]
        up.items.append(item)
        up.progress_s = now_s
        self._silent.pop(sender, None)
        if up.expected < up.count:
            up.retries = 0
            up.last_request_s = now_s
            return [self._request(up)]
        self.upload = None
        out = self._swap_ack(sender, up.items)
        self._completed = (sender, up.count - 1) if len(out) == 1 else None
        return out

    def _on_ack(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        self._snapshots.pop(sender, None)          # end of that sender's download
        up = self.upload
        if (up is not None and up.partner == sender and msg.type != ACCEPTED
                and msg.mission_type == MISSION_TYPE_MISSION):
            self.upload = None                     # the uploader cancelled
        return []

    def _on_partial(self, msg, now_s: float) -> list:
        return [self._ack(self._sender(msg), UNSUPPORTED, msg.mission_type)]

    # --- download -------------------------------------------------------------------------
    def _on_request_list(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        if msg.mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, msg.mission_type)]
        if sender not in self._snapshots and len(self._snapshots) >= self.MAX_DOWNLOAD_SNAPSHOTS:
            self._snapshots.pop(next(iter(self._snapshots)))
        self._snapshots[sender] = (self.store.items, now_s)
        return [self.mav.mission_count_encode(sender[0], sender[1], len(self.store.items),
                                              MISSION_TYPE_MISSION)]

    def _on_request(self, msg, now_s: float, legacy: bool) -> list:
        sender = self._sender(msg)
        if msg.mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, msg.mission_type)]
        items = self.store.items
        if sender in self._snapshots:
            items = self._snapshots[sender][0]
            self._snapshots[sender] = (items, now_s)
        seq = msg.seq
        if not 0 <= seq < len(items):
            return [self._ack(sender, INVALID_SEQUENCE)]
        item = items[seq]
        current = int(items is self.store.items and seq == self.store.current)
        if legacy and self.legacy_request_reply == "MISSION_ITEM":
            return [self._legacy_item(item, sender, current)]
        return [self.mav.mission_item_int_encode(
            sender[0], sender[1], item.seq, item.frame, item.command, current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, MISSION_TYPE_MISSION)]

    def _legacy_item(self, item: MissionItem, to, current: int):
        if item.frame in GLOBAL_FRAMES:
            x, y = item.x / DEG_E7, item.y / DEG_E7
        else:
            x, y = float(item.x), float(item.y)
        return self.mav.mission_item_encode(
            to[0], to[1], item.seq, TO_LEGACY_FRAME.get(item.frame, item.frame), item.command,
            current, item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            x, y, item.z, MISSION_TYPE_MISSION)

    # --- clear ----------------------------------------------------------------------------
    def _on_clear(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        mission_type = msg.mission_type
        if mission_type not in (MISSION_TYPE_MISSION, MISSION_TYPE_ALL):
            return [self._ack(sender, UNSUPPORTED, mission_type)]
        if self.upload is not None:
            if self.upload.partner != sender:
                return [self._ack(sender, DENIED, mission_type)]
            self.upload = None                     # the uploader gave up and clears
        self._completed = None
        return self._swap_ack(sender, [], mission_type)


__all__ = ["MissionItem", "MissionStore", "MissionProtocol", "Refused", "build_item",
           "DEFAULT_COMMANDS"]
