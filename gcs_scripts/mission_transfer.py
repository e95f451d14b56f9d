"""Mission transfers from the ground station (mavlink.io "Mission Protocol"): upload,
download, clear, set current.

- Upload: MISSION_COUNT -> for each MISSION_REQUEST_INT (or legacy MISSION_REQUEST) the
  requested item as MISSION_ITEM_INT (or legacy MISSION_ITEM) -> MISSION_ACK. Items are sent
  in whatever order the vehicle asks. Timeout 1500 ms ("Timeout (default)") for each answer;
  on a timeout the last message is sent again, MISSION_COUNT before the first request (the
  spec's retry of the count), the last item afterwards (it makes the vehicle re-request or
  re-send its final ACK), up to 5 retries ("Retries (max)"), then the upload is cancelled
  with MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED). A MISSION_ACK with an error ends it with
  ``MissionRefused`` naming the MAV_MISSION_RESULT. An ACCEPTED ack before the last item was
  requested is stale (an earlier transaction's) and is ignored.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(i) ->
  MISSION_ITEM_INT(i) ... -> MISSION_ACK(ACCEPTED); each request is retried on timeout.
- Clear: MISSION_CLEAR_ALL -> MISSION_ACK. Set current: MISSION_SET_CURRENT -> MISSION_CURRENT.
"""
from __future__ import annotations

import time

from gcs_scripts.mission_client import (MISSION_TYPE_MISSION, RETRIES, TIMEOUT_S, MavlinkError,
                                        MissionRefused, ProtocolTimeout, for_us, mavlink,
                                        mission_result_name, receive, refusal_reason)
from gcs_scripts.mission_files import check_items
from gcs_scripts.mission_wire import item_from_message, item_int_message, item_message


def _cancel(conn, mission_type: int) -> None:
    try:
        conn.mav.mission_ack_send(conn.target_system, conn.target_component,
                                  mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)
    except OSError:
        pass


def upload(conn, items, progress=None, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
           mission_type: int = MISSION_TYPE_MISSION) -> str:
    """Upload ``items`` (item 0 = home; sent with seq = position in the list). ``progress``
    (sent, total) is called as items go out. Returns the ACK's result name
    ('MAV_MISSION_ACCEPTED'); raises MissionRefused or ProtocolTimeout."""
    items = check_items(items, "upload")          # MissionFileError before anything is sent
    n = len(items)
    tgt = (conn.target_system, conn.target_component)

    def send_count():
        conn.mav.mission_count_send(*tgt, n, mission_type)

    resend, tries, highest = send_count, 0, -1
    resend()
    while True:
        m = receive(conn, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), timeout_s)
        if m is None:
            tries += 1
            if tries > retries:
                _cancel(conn, mission_type)
                what = ("MISSION_REQUEST for item 0 after MISSION_COUNT" if highest < 0 else
                        f"MISSION_REQUEST after item {highest}" if highest < n - 1 else
                        "MISSION_ACK after the last item")
                raise ProtocolTimeout(f"upload: no {what} within {timeout_s:g} s, "
                                      f"{retries} retries")
            resend()
            continue
        if not for_us(conn, m) or getattr(m, "mission_type", 0) != mission_type:
            continue
        if m.get_type() == "MISSION_ACK":
            if m.type != mavlink.MAV_MISSION_ACCEPTED:
                detail = f"at item {highest}" if highest >= 0 else "the count"
                raise MissionRefused("upload", m.type, detail + refusal_reason(conn))
            if n == 0 or highest == n - 1:
                return mission_result_name(m.type)
            continue                        # stale ACCEPTED from an earlier transaction
        seq = m.seq
        if not 0 <= seq < n:
            _cancel(conn, mission_type)
            raise MavlinkError(f"upload: the vehicle requested item {seq} of a {n}-item "
                               "mission")
        legacy = m.get_type() == "MISSION_REQUEST"
        msg = (item_message if legacy else item_int_message)(conn, items[seq], seq,
                                                             mission_type)

        def resend(msg=msg):
            conn.mav.send(msg)

        resend()
        tries = 0
        if seq > highest:
            highest = seq
            if progress is not None:
                progress(seq + 1, n)


def download(conn, progress=None, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
             mission_type: int = MISSION_TYPE_MISSION, normalise_frames: bool = True):
    """The vehicle's mission as a list of MissionItem (item 0 = home)."""
    tgt = (conn.target_system, conn.target_component)

    def ask(send, types, what, seq=None):
        for _ in range(retries + 1):
            send()
            deadline = time.monotonic() + timeout_s
            while True:
                m = receive(conn, types + ("MISSION_ACK",), max(0.0, deadline - time.monotonic()))
                if m is None:
                    break
                if not for_us(conn, m) or getattr(m, "mission_type", 0) != mission_type:
                    continue
                if m.get_type() == "MISSION_ACK":
                    if m.type != mavlink.MAV_MISSION_ACCEPTED:
                        raise MissionRefused("download", m.type, what + refusal_reason(conn))
                    continue
                if seq is not None and m.seq != seq:
                    continue                # a late answer to an earlier request
                return m
        _cancel(conn, mission_type)
        raise ProtocolTimeout(f"download: no answer to the request for {what} within "
                              f"{timeout_s:g} s, {retries} retries")

    m = ask(lambda: conn.mav.mission_request_list_send(*tgt, mission_type), ("MISSION_COUNT",),
            "the count")
    count = m.count
    items = []
    for seq in range(count):
        m = ask(lambda s=seq: conn.mav.mission_request_int_send(*tgt, s, mission_type),
                ("MISSION_ITEM_INT", "MISSION_ITEM"), f"item {seq}", seq)
        items.append(item_from_message(m, normalise_frames))
        if progress is not None:
            progress(seq + 1, count)
    conn.mav.mission_ack_send(*tgt, mavlink.MAV_MISSION_ACCEPTED, mission_type)
    return items


def clear(conn, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
          mission_type: int = MISSION_TYPE_MISSION) -> str:
    """MISSION_CLEAR_ALL -> MISSION_ACK."""
    tgt = (conn.target_system, conn.target_component)
    for _ in range(retries + 1):
        conn.mav.mission_clear_all_send(*tgt, mission_type)
        deadline = time.monotonic() + timeout_s
        while True:
            m = receive(conn, ("MISSION_ACK",), max(0.0, deadline - time.monotonic()))
            if m is None:
                break
            if not for_us(conn, m) or getattr(m, "mission_type", 0) != mission_type:
                continue
            if m.type != mavlink.MAV_MISSION_ACCEPTED:
                raise MissionRefused("clear", m.type, refusal_reason(conn).lstrip("; "))
            return mission_result_name(m.type)
    raise ProtocolTimeout(f"clear: no MISSION_ACK within {timeout_s:g} s, {retries} retries")


def set_current(conn, seq: int, timeout_s: float = TIMEOUT_S, retries: int = RETRIES) -> int:
    """MISSION_SET_CURRENT -> MISSION_CURRENT(seq). Returns the seq the vehicle reports."""
    tgt = (conn.target_system, conn.target_component)
    for _ in range(retries + 1):
        t0 = time.monotonic()
        conn.mav.mission_set_current_send(*tgt, seq)
        deadline = t0 + timeout_s
        while True:
            m = receive(conn, ("MISSION_CURRENT",), max(0.0, deadline - time.monotonic()))
            if m is None:
                break
            if m.seq == seq:
                return m.seq
            refusal = refusal_reason(conn, since=t0)
            if refusal:
                raise MavlinkError(f"set current {seq} refused{refusal}")
    raise ProtocolTimeout(f"set current: no MISSION_CURRENT({seq}) within {timeout_s:g} s, "
                          f"{retries} retries")
