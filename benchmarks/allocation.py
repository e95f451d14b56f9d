"""Thrust allocation benchmark: "lsq" against "pinv" (both desaturations) on one frame.

    python -m benchmarks.allocation [--frame vectored6] [--demands 2000] [--json]

Over a seeded set of random demands (a random direction in the space of tau scaled per axis by
that axis's reach, times a magnitude uniform in [0, 1.6], so roughly half are reachable) it
reports, per method:

- time per ``allocate`` call (median and p99, us; median apart on reachable and on saturating
  demands) and calls per second (1 / mean);
- on the reachable demands (those "lsq", which reaches the whole attainable set, meets exactly):
  mean and max |tau - B f|, the share the method nevertheless scales down, mean max_i |f_i|
  and mean |f|_2 (thrust use);
- on the saturating demands: mean |tau - B f|, its mean per axis, and the angle between tau
  and B f (deg, mean and max).

|tau - B f| and the angle are taken in raw units, N and N m together, as the least-squares
metric of "lsq" is. Pure Python timings depend on the machine: compare the columns, not runs.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np

from autopilot.allocation import Allocator
from autopilot.model import Frame, load_frame

METHODS = (("pinv", "priority"), ("pinv", "uniform"), ("lsq", "priority"))
SEED = 20240611
MAX_MAGNITUDE = 1.6


def label(method: str, desaturation: str) -> str:
    return f"pinv/{desaturation}" if method == "pinv" else method


def axis_reach(frame: Frame) -> np.ndarray:
    """Largest positive demand on each axis alone that the min-norm solution fits."""
    P = np.linalg.pinv(frame.B)
    lo, up = frame.lower_n, frame.upper_n
    reach = []
    for k in range(4):
        col = P[:, k]
        with np.errstate(divide="ignore"):
            limits = np.where(col > 0, up / col, np.where(col < 0, lo / col, np.inf))
        reach.append(float(limits.min()))
    return np.array(reach)


def demands(frame: Frame, count: int, seed: int = SEED) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(count, 4))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return axis_reach(frame) * u * rng.uniform(0.0, MAX_MAGNITUDE, size=(count, 1))


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between a and b (deg), 2 atan2(|a^ - b^|, |a^ + b^|): exact near 0, unlike acos."""
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return 0.0 if na == nb else 90.0
    ua, ub = a / na, b / nb
    return math.degrees(2.0 * math.atan2(float(np.linalg.norm(ua - ub)),
                                         float(np.linalg.norm(ua + ub))))


def time_calls(alloc: Allocator, taus: list[tuple[float, ...]], repeat: int) -> list[float]:
    """Per-call wall time (us) of ``alloc.allocate`` over ``taus``, ``repeat`` times."""
    clock = time.perf_counter_ns
    call = alloc.allocate
    out = []
    for _ in range(repeat):
        for tau in taus:
            t0 = clock()
            call(tau)
            out.append((clock() - t0) * 1e-3)
    return out


def run(frame_name: str = "vectored6", count: int = 2000) -> dict:
    t_start = time.perf_counter()
    frame = load_frame(frame_name)
    B = frame.B
    taus = demands(frame, count)
    tau_list = [tuple(float(x) for x in t) for t in taus]
    reference = Allocator(frame, "lsq")
    reachable = np.array([not reference.allocate(t).saturated for t in tau_list])
    result: dict = {"frame": frame_name, "demands": count, "seed": SEED,
                    "reachable_share": float(reachable.mean()),
                    "axis_reach": [round(float(x), 3) for x in axis_reach(frame)],
                    "methods": {}}
    for method, desat in METHODS:
        alloc = Allocator(frame, method, desaturation=desat)
        out = [alloc.allocate(t) for t in tau_list]
        f = np.array([a.thrust_n for a in out])
        achieved = f @ B.T
        err = np.linalg.norm(taus - achieved, axis=1)
        flagged = np.array([a.saturated for a in out])
        sat = ~reachable
        angles = [angle_deg(t, a) for t, a in zip(taus[sat], achieved[sat])]
        repeat = 5 if method == "pinv" else 1
        raw = np.array(time_calls(alloc, tau_list, repeat)).reshape(repeat, count)
        times = sorted(raw.ravel().tolist())
        p99 = times[min(len(times) - 1, int(0.99 * len(times)))]
        axis_err = np.abs(taus - achieved)
        result["methods"][label(method, desat)] = {
            "us_median": statistics.median(times),
            "us_p99": p99,
            "us_median_reachable": float(np.median(raw[:, reachable])),
            "us_median_saturating": float(np.median(raw[:, sat])) if sat.any() else 0.0,
            "calls_per_s": 1e6 / statistics.fmean(times),
            "reachable_err_mean": float(err[reachable].mean()),
            "reachable_err_max": float(err[reachable].max()),
            "reachable_scaled_share": float(flagged[reachable].mean()),
            "reachable_max_f_mean": float(np.abs(f[reachable]).max(axis=1).mean()),
            "reachable_norm_f_mean": float(np.linalg.norm(f[reachable], axis=1).mean()),
            "saturating_err_mean": float(err[sat].mean()) if sat.any() else 0.0,
            "saturating_axis_err_mean": [float(x) for x in axis_err[sat].mean(axis=0)]
            if sat.any() else [0.0] * 4,
            "saturating_dir_err_deg_mean": statistics.fmean(angles) if angles else 0.0,
            "saturating_dir_err_deg_max": max(angles) if angles else 0.0,
            "flagged_share": float(flagged.mean()),
        }
    result["wall_s"] = time.perf_counter() - t_start
    return result


ROWS = (("us per call, median", "us_median", "{:.1f}"),
        ("us per call, p99", "us_p99", "{:.1f}"),
        ("us median, reachable demands", "us_median_reachable", "{:.1f}"),
        ("us median, saturating demands", "us_median_saturating", "{:.1f}"),
        ("calls/s", "calls_per_s", "{:,.0f}"),
        ("reachable: mean |tau err|", "reachable_err_mean", "{:.2e}"),
        ("reachable: max |tau err|", "reachable_err_max", "{:.2e}"),
        ("reachable: share scaled", "reachable_scaled_share", "{:.2%}"),
        ("reachable: mean max|f| (N)", "reachable_max_f_mean", "{:.2f}"),
        ("reachable: mean |f|_2 (N)", "reachable_norm_f_mean", "{:.2f}"),
        ("saturating: mean |tau err|", "saturating_err_mean", "{:.2f}"),
        ("saturating: mean |err| X, Y, Z, N", "saturating_axis_err_mean", None),
        ("saturating: mean dir err (deg)", "saturating_dir_err_deg_mean", "{:.2f}"),
        ("saturating: max dir err (deg)", "saturating_dir_err_deg_max", "{:.2f}"),
        ("flagged saturated", "flagged_share", "{:.2%}"))


def print_report(result: dict) -> None:
    names = list(result["methods"])
    print(f"allocation on {result['frame']}: {result['demands']} demands (seed {result['seed']}), "
          f"{result['reachable_share']:.1%} reachable; axis reach X, Y, Z, N = "
          f"{', '.join(str(x) for x in result['axis_reach'])}")
    print("| | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for title, key, fmt in ROWS:
        if fmt is None:
            cells = [" / ".join(f"{x:.1f}" for x in result["methods"][n][key]) for n in names]
        else:
            cells = [fmt.format(result["methods"][n][key]) for n in names]
        print(f"| {title} | " + " | ".join(cells) + " |")
    print(f"(|tau err| in raw units, N and N m together; wall {result['wall_s']:.1f} s)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frame", default="vectored6", help="config/frames/<name>.yaml")
    ap.add_argument("--demands", type=int, default=2000, help="random demands (seeded)")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = ap.parse_args(argv)
    result = run(args.frame, max(1, args.demands))
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print_report(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
