"""The MAVLink parameter protocol (mavlink.io "Parameter Protocol"), pure and socket-free.

``ParamProtocol`` turns PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET into outgoing
pymavlink message objects (not packed: the link packs, sends to every peer and logs them) over
the vehicle core's ``ParameterStore`` (autopilot/core/parameters.py: the table, validation and
persistence); ``poll`` paces the PARAM_VALUE stream of a list request and debounces the saves
of changes made outside PARAM_SET.

Protocol choices (sources: mavlink.io/en/services/parameter.html, ArduPilot
libraries/GCS_MAVLink/GCS_Param.cpp, QGroundControl src/FactSystem/ParameterManager.cc and
APMFirmwarePlugin.cc):

- Encoding: C cast, as ArduPilot does (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST): an INT32
  parameter travels as the float of its value with ``param_type`` INT32. QGC converts C-cast
  values to and from its union for autopilots that say ARDUPILOTMEGA
  (``APMFirmwarePlugin::_handleIncomingParamValue``), which the heartbeat does. INT32 values are
  kept within +-2^24 so the float is exact. PARAM_SET's ``param_type`` is ignored (the stored
  type decides; ArduPilot does the same), but an INT32 parameter refuses a non-integral value.
- ``param_index`` in PARAM_VALUE is always the parameter's real index (0..count-1), also in
  the answers to a read by name and to a PARAM_SET, where ArduPilot sends 65535. The spec
  defines the field as the index of this parameter; QGC matches a read-by-index answer on the
  index and a set or read-by-name answer on the name, so the real index satisfies both.
- PARAM_SET is always answered with a PARAM_VALUE: the new value when accepted, the current
  one when refused (out of range, not finite, not integral for INT32, not an allowed value).
- An accepted PARAM_SET is saved (atomically, with ``--state``) before its PARAM_VALUE goes
  out, so an acknowledged value survives a kill -9. If the save fails the value held before
  is put back, the PARAM_VALUE carries it and a STATUSTEXT ERROR "Param NAME not saved"
  follows. ArduPilot keeps the new value in RAM and queues the write (AP_Param::save), so
  its GCS shows a value the next boot loses; here the GCS is never told of a value the vehicle
  could not keep, and the table a GCS holds is the one the vehicle restarts with.
  A PARAM_SET for an unknown name gets no PARAM_VALUE: echoing a name the vehicle does not
  have would make a GCS add it to its table (QGC creates a Fact for any PARAM_VALUE name), and
  ArduPilot drops it silently (``handle_param_set``: ``if (vp == nullptr) return;``).
- An unknown name or index in PARAM_REQUEST_READ gets no PARAM_VALUE (spec). For it and for an
  unknown or refused PARAM_SET we emit the STATUSTEXT the spec recommends ("the drone should
  emit STATUS_TEXT"), at most one per ``statustext_interval_s``, and count it in ``counters``.
- Messages addressed to another system or component (target not 0 and not ours) are ignored.
- PARAM_REQUEST_LIST restarts the stream from index 0; ``poll`` sends up to ``batch`` values
  per call and at most one batch per ``interval_s`` (20 per 10 ms: 2000/s, whatever the loop
  rate), so the stream yields to other traffic as the spec asks."""
from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Any

from autopilot.core.parameters import ParameterStore, format_value
from autopilot.mavlink.gcs_link import addressed_to

log = logging.getLogger(__name__)

MAV_SEVERITY_ERROR = 3
MAV_SEVERITY_WARNING = 4


def decode_param_id(raw: Any) -> str:
    """The name in a 16-byte ``param_id`` field, as str, up to the first NUL.

    pymavlink gives str (recent versions, NULs stripped) or bytes (older ones, padded)."""
    if raw is None:
        return ""
    if isinstance(raw, (bytes, bytearray)):
        raw = bytes(raw).split(b"\0", 1)[0].decode("ascii", errors="replace")
    return str(raw).split("\0", 1)[0]



class ParamProtocol:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE (and STATUSTEXT).

    ``mav`` is a pymavlink ``MAVLink`` object, used only to build messages. ``handle`` takes
    any received message (others return []) and ``poll`` is called every loop iteration;
    both return the messages to send, in order."""

    def __init__(self, mav, store: ParameterStore, sysid: int = 1, compid: int = 1, *,
                 batch: int = 20, interval_s: float = 0.01, save_delay_s: float = 0.5,
                 statustext_interval_s: float = 1.0):
        if batch < 1:
            raise ValueError("batch must be >= 1")
        self.mav = mav
        self.store = store
        self.sysid = sysid
        self.compid = compid
        self.batch = batch
        self.interval_s = interval_s
        self.save_delay_s = save_delay_s
        self.statustext_interval_s = statustext_interval_s
        self.counters: Counter = Counter()
        self._stream_next: int | None = None      # next index of a list stream
        self._next_batch_s = -math.inf
        self._announce: list[int] = []           # indices changed outside PARAM_SET
        self._setting: str | None = None
        self._save_due: float | None = None
        self._next_statustext_s = -math.inf
        store.add_listener(self._changed)

    @property
    def streaming(self) -> bool:
        return self._stream_next is not None

    # ------------------------------------------------------------------ messages
    def value_message(self, index: int):
        """PARAM_VALUE for the parameter at ``index`` (C-cast: INT32 as its float value)."""
        p = self.store.param(index)
        return self.mav.param_value_encode(p.name.encode("ascii"), self.store.value_at(index),
                                           p.type, len(self.store), index)

    def _statustext(self, now_s: float, text: str) -> list:
        log.warning("%s", text)
        if now_s < self._next_statustext_s:
            return []
        self._next_statustext_s = now_s + self.statustext_interval_s
        return [self.mav.statustext_encode(MAV_SEVERITY_WARNING,
                                           text.encode("ascii", "replace")[:50])]

    def handle(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return []
        if not addressed_to(msg, self.sysid, self.compid):
            self.counters["ignored_target"] += 1
            return []
        if kind == "PARAM_REQUEST_LIST":
            self.counters["list"] += 1
            self._stream_next = 0 if len(self.store) else None
            self._next_batch_s = -math.inf
            return []
        if kind == "PARAM_REQUEST_READ":
            return self._read(msg, now_s)
        return self._set(msg, now_s)

    def _read(self, msg, now_s: float) -> list:
        index = int(msg.param_index)
        if index == -1:
            name = decode_param_id(msg.param_id)
            if name not in self.store:
                self.counters["read_unknown"] += 1
                return self._statustext(now_s, f"Unknown param {name}")
            index = self.store.index_of(name)
        elif not 0 <= index < len(self.store):
            self.counters["read_unknown"] += 1
            return self._statustext(now_s, f"Unknown param index {index}")
        self.counters["read"] += 1
        return [self.value_message(index)]

    def _set(self, msg, now_s: float) -> list:
        name = decode_param_id(msg.param_id)
        if name not in self.store:
            self.counters["set_unknown"] += 1
            return self._statustext(now_s, f"Unknown param {name}")
        value = msg.param_value
        before = self.store.get(name)
        accepted = self._write(name, value)
        failed = accepted and not self.flush(now_s)
        if failed:                                 # not kept: the value held before stands
            self._write(name, before)
        out = [self.value_message(self.store.index_of(name))]
        if failed:
            out.append(self.mav.statustext_encode(
                MAV_SEVERITY_ERROR, f"Param {name} not saved".encode("ascii", "replace")[:50]))
        elif accepted:
            self.counters["set"] += 1
        else:
            self.counters["set_refused"] += 1
            _, problem = self.store.check(name, value)
            out += self._statustext(now_s, f"{name} {format_value(value)} refused: {problem}")
        return out

    def _write(self, name: str, value) -> bool:
        self._setting = name
        try:
            return self.store.set(name, value)
        finally:
            self._setting = None

    def current_value(self, msg) -> list:
        """The unchanged PARAM_VALUE for a refused PARAM_SET (autopilot/mavlink/gcs_filter.py);
        nothing for a name the vehicle does not have."""
        name = decode_param_id(getattr(msg, "param_id", None))
        return [self.value_message(self.store.index_of(name))] if name in self.store else []

    def _changed(self, name: str, _value: float) -> None:
        if name != self._setting:
            index = self.store.index_of(name)
            if index not in self._announce:
                self._announce.append(index)

    # ------------------------------------------------------------------ periodic
    def poll(self, now_s: float) -> list:
        """Changes made outside PARAM_SET, the next batch of a list stream, and the debounced
        save of changed values."""
        out = [self.value_message(i) for i in self._announce]
        self._announce.clear()
        if self._stream_next is not None and now_s >= self._next_batch_s - 1e-6:
            self._next_batch_s = now_s + self.interval_s
            end = min(self._stream_next + self.batch, len(self.store))
            out += [self.value_message(i) for i in range(self._stream_next, end)]
            self._stream_next = end if end < len(self.store) else None
        self._maybe_save(now_s)
        return out

    def _maybe_save(self, now_s: float) -> None:
        if not self.store.dirty:
            self._save_due = None
            return
        if self._save_due is None:
            self._save_due = now_s + self.save_delay_s
        if now_s >= self._save_due:
            self.flush(now_s)

    def flush(self, now_s: float = 0.0) -> bool:
        """Save now if anything changed (also at shutdown); False if the write failed, which
        is logged, counted and retried 5 s later: the vehicle keeps flying."""
        if not self.store.dirty:
            return True
        try:
            self.store.save()
        except OSError as exc:
            self.counters["save_error"] += 1
            log.error("saving parameters to %s failed: %s", self.store.persist_path, exc)
            self._save_due = now_s + 5.0
            return False
        self._save_due = None
        return True
