"""The DroneCAN fast path against the ``dronecan`` package: speed, and bit-for-bit agreement.

    python -m benchmarks.dronecan_codec [--json] [--cases N] [--seed S] [--repeats R]

1. Speed: microseconds per encode (values -> python-can frames, ``codec.encode_*`` against
   ``codec.reference_*``) and per decode (the frames pushed through a ``Reassembler`` until it
   hands out the transfer, ``fast=True`` against ``fast=False``) of a six-ESC RawCommand, an
   esc.Status and a NodeStatus: the median (and min) of ``--repeats`` short timeit runs.
2. Agreement: ``--cases`` seeded random cases, RawCommand, esc.Status and NodeStatus in turn,
   ESC counts cycling 1..20 and transfer ids 0..31 (every pair within 480 cases), any node id and
   priority, values in and out of range, float16 specials, ties and random bit patterns. A case
   passes when the fast frames equal dronecan's byte for byte (CAN id, data) and the fast
   decoder gives dronecan's values (floats compared bit for bit) both for those frames and for a
   random payload of the message's length.

tests/test_dronecan_fast.py runs the same check on 10,000 cases; this is the long form.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import struct
import sys
import timeit
from typing import Any, Callable

import can

from autopilot.protocol import dronecan_codec as codec
from autopilot.protocol import dronecan_fast as fast

SIX_ESCS = [819, -1638, 2457, -3276, 4096, -4915]
KINDS = (codec.RAW_COMMAND, codec.ESC_STATUS, codec.NODE_STATUS)
_F16_MAX_BITS = 0x7BFF


# ------------------------------------------------------------------------------ random cases

def _f16_value(rng: random.Random) -> float:
    return fast.float_from_f16(rng.getrandbits(16))


def random_float(rng: random.Random) -> float:
    """A float16 field's value: ordinary, tiny, huge, special, a float16 value or a tie."""
    pick = rng.randrange(7)
    if pick == 0:
        return rng.choice((0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 65504.0,
                           65519.99, 65520.0, -65520.0, 1e300, 2.0 ** -24, 2.0 ** -25,
                           2.0 ** -14, 5e-324))
    if pick == 1:
        return rng.uniform(-100.0, 400.0)
    if pick == 2:
        return rng.choice((-1.0, 1.0)) * 10.0 ** rng.uniform(-9.0, 6.0)
    if pick == 3:
        return struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))[0]
    if pick == 4:
        return _f16_value(rng)
    bits = rng.randrange(_F16_MAX_BITS)                   # halfway between two float16 values
    lo, hi = fast.float_from_f16(bits), fast.float_from_f16(bits + 1)
    return rng.choice((-1.0, 1.0)) * (lo + hi) / 2.0


def _int(rng: random.Random, lo: int, hi: int, over: int) -> int:
    """Mostly in lo..hi, sometimes up to ``over`` beyond either end."""
    if rng.random() < 0.15:
        return rng.choice((lo - rng.randint(1, over), hi + rng.randint(1, over), lo, hi))
    return rng.randint(lo, hi)


def random_args(kind: str, n_escs: int, rng: random.Random) -> dict[str, Any]:
    """Keyword arguments of ``codec.encode_*`` / ``codec.reference_*`` for one message."""
    if kind == codec.RAW_COMMAND:
        return {"raw": [_int(rng, -8191, 8191, 20000) for _ in range(n_escs)]}
    if kind == codec.ESC_STATUS:
        return {"esc_index": _int(rng, 0, 31, 10), "rpm": _int(rng, -131072, 131071, 100000),
                "voltage": random_float(rng), "current": random_float(rng),
                "temperature_k": random_float(rng),
                "error_count": _int(rng, 0, fast.UINT32_MAX, 1000),
                "power_rating_pct": _int(rng, 0, 127, 100)}
    return {"uptime_s": rng.uniform(-10.0, 2.0 ** 33), "health": rng.randint(0, 7),
            "mode": rng.randint(0, 15), "sub_mode": rng.randint(0, 15),
            "vendor_status": rng.randint(0, 0x1FFFF)}


_ENCODERS: dict[str, tuple[Callable[..., list[can.Message]], Callable[..., list[can.Message]]]] = {
    codec.RAW_COMMAND: (codec.encode_raw_values, codec.reference_raw_values),
    codec.ESC_STATUS: (codec.encode_esc_status, codec.reference_esc_status),
    codec.NODE_STATUS: (codec.encode_node_status, codec.reference_node_status),
}
_LAYOUT = {codec.RAW_COMMAND: (fast.RAW_COMMAND_DTID, fast.RAW_COMMAND_CRC),
           codec.ESC_STATUS: (fast.ESC_STATUS_DTID, fast.ESC_STATUS_CRC),
           codec.NODE_STATUS: (fast.NODE_STATUS_DTID, fast.NODE_STATUS_CRC)}


def encode(kind: str, args: dict[str, Any], node_id: int, tid: int, priority: int,
           reference: bool = False) -> list[can.Message]:
    fn = _ENCODERS[kind][reference]
    if kind == codec.ESC_STATUS:
        args = dict(args)
        return fn(args.pop("esc_index"), node_id, tid, priority=priority, **args)
    if kind == codec.RAW_COMMAND:
        return fn(args["raw"], node_id, tid, priority)
    return fn(node_id=node_id, transfer_id=tid, priority=priority, **args)


# ------------------------------------------------------------------------------ comparison

def _canonical(value: Any) -> Any:
    """Floats as their bits (NaN payloads and -0.0 count), arrays as tuples."""
    if isinstance(value, float):
        return struct.pack("<d", value)
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ArrayValue":
        return tuple(_canonical(v) for v in value)
    return value


def same_decoding(fast_d: codec.Decoded | None, ref_d: codec.Decoded | None) -> bool:
    if fast_d is None or ref_d is None:
        return fast_d is None and ref_d is None
    if (fast_d.name, fast_d.source_node_id, fast_d.transfer_id) != \
            (ref_d.name, ref_d.source_node_id, ref_d.transfer_id):
        return False
    fields = fast_d.payload._fields
    return all(_canonical(getattr(fast_d.payload, f)) == _canonical(getattr(ref_d.payload, f))
               for f in fields)


def _frames_key(frames: list[can.Message]) -> list[tuple[int, bool, bytes]]:
    return [(f.arbitration_id, f.is_extended_id, bytes(f.data)) for f in frames]


def _decode(frames: list[can.Message], fast_path: bool) -> codec.Decoded | None:
    decoded = list(codec.Reassembler(fast=fast_path).feed(frames))
    return decoded[0] if len(decoded) == 1 else None


def _payload_frames(kind: str, payload: bytes, node_id: int, tid: int,
                    priority: int) -> list[can.Message]:
    dtid, base_crc = _LAYOUT[kind]
    ident = fast.can_id(priority, dtid, node_id)
    return [can.Message(arbitration_id=ident, data=d, is_extended_id=True)
            for d in fast.split_transfer(payload, tid, base_crc)]


def check_case(k: int, rng: random.Random) -> bool:
    """Case ``k``: its kind, ESC count and transfer id from k, the rest from ``rng``."""
    kind, m = KINDS[k % 3], k // 3
    n_escs, tid = m % fast.RAW_COMMAND_MAX_ESCS + 1, m % 32
    node_id, priority = rng.randint(1, 127), rng.randint(0, 31)
    args = random_args(kind, n_escs, rng)
    ours = encode(kind, args, node_id, tid, priority)
    ref = encode(kind, args, node_id, tid, priority, reference=True)
    if _frames_key(ours) != _frames_key(ref):
        return False
    if not same_decoding(_decode(ref, True), _decode(ref, False)):
        return False
    size = len(fast.pack_raw_command([0] * n_escs)) if kind == codec.RAW_COMMAND else \
        fast.ESC_STATUS_BYTES if kind == codec.ESC_STATUS else fast.NODE_STATUS_BYTES
    frames = _payload_frames(kind, rng.randbytes(size), node_id, tid, priority)
    return same_decoding(_decode(frames, True), _decode(frames, False))


def check(cases: int, seed: int = 1) -> tuple[int, list[int]]:
    """(cases passed, the indices of those that failed)."""
    rng = random.Random(seed)
    failed = [k for k in range(cases) if not check_case(k, rng)]
    return cases - len(failed), failed


# ------------------------------------------------------------------------------ timing

def _timeit_us(fn: Callable[[], Any], number: int, repeats: int) -> tuple[float, float]:
    """(median, min) us per call over ``repeats`` runs of ``number`` calls: each run short
    (~1 ms), so most fit in one time slice on a shared machine."""
    runs = [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeats)]
    return statistics.median(runs), min(runs)


def _decoder(frames: list[can.Message], fast_path: bool) -> Callable[[], Any]:
    push = codec.Reassembler(fast=fast_path).push

    def run() -> Any:
        for msg in frames:
            out = push(msg)
        return out
    return run


_STATUS = {"rpm": -2400, "voltage": 15.8, "current": 2.5, "temperature_k": 293.15,
           "error_count": 4, "power_rating_pct": 40}
# label -> (fast encoder, reference encoder), each a call with the hot path's arguments
_TIMED: dict[str, tuple[Callable[[], list[can.Message]], Callable[[], list[can.Message]]]] = {
    "raw_command_6": (lambda: codec.encode_raw_values(SIX_ESCS, 10, 7),
                      lambda: codec.reference_raw_values(SIX_ESCS, 10, 7)),
    "esc_status": (lambda: codec.encode_esc_status(3, 23, 7, **_STATUS),
                   lambda: codec.reference_esc_status(3, 23, 7, **_STATUS)),
    "node_status": (lambda: codec.encode_node_status(12.0, 0, 0, 10, 7),
                    lambda: codec.reference_node_status(12.0, 0, 0, 10, 7)),
}


def timings(repeats: int) -> dict[str, dict[str, float]]:
    """Per message: fast / dronecan encode and decode, median and min us, and the totals."""
    out = {}
    for label, encoders in _TIMED.items():
        row = {}
        for path, encoder, number in (("fast", encoders[0], 200), ("dronecan", encoders[1], 10)):
            for step, fn in (("encode", encoder), ("decode", _decoder(encoder(), path == "fast"))):
                row[f"{path}_{step}_us"], row[f"{path}_{step}_us_min"] = \
                    _timeit_us(fn, number, repeats)
            row[f"{path}_total_us"] = row[f"{path}_encode_us"] + row[f"{path}_decode_us"]
        out[label] = row
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cases", type=int, default=100_000, help="bit-exact cases (100000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=101,
                    help="timeit runs of ~1 ms each; the median (101)")
    args = ap.parse_args(argv)
    result: dict[str, Any] = {"timings_us": timings(args.repeats)}
    passed, failed = check(args.cases, args.seed)
    result.update(cases=args.cases, bit_exact=passed, failed_cases=failed[:20], seed=args.seed)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for label, row in result["timings_us"].items():
            print(f"{label:14s} fast: encode {row['fast_encode_us']:6.2f} us, decode "
                  f"{row['fast_decode_us']:6.2f} us, total {row['fast_total_us']:6.2f} us | "
                  f"dronecan: encode {row['dronecan_encode_us']:6.1f} us, decode "
                  f"{row['dronecan_decode_us']:6.1f} us, total {row['dronecan_total_us']:6.1f} us")
        print(f"bit-exact with dronecan: {passed} / {args.cases} cases (seed {args.seed})"
              + (f", failed: {failed[:20]}" if failed else ""))
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
