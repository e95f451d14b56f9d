"""Cost of the estimator per 200 Hz autopilot iteration (predict + the updates due + estimate).

    python -m autopilot.estimation.bench [--iterations 10000] [--estimator ekf|passthrough]

Samples follow the DESIGN 6 rates (IMU 200 Hz with the magnetometer at 50 Hz, depth 50 Hz,
position fix 5 Hz, DVL bottom track 10 Hz and water track 5 Hz) on a vehicle circling through
a current; they are built before timing, so only the estimator is measured (time.perf_counter
around each iteration). Prints the median, p99 and max in microseconds, overall and for the
iteration with every sensor at once.
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from autopilot.estimation import ESTIMATORS, make_estimator
from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix


def _samples(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    out = []
    ur, vr, r = 0.5, 0.1, 0.05
    cn, ce = 0.3, -0.2
    x = y = 0.0
    for i in range(n):
        t = 0.005 * (i + 1)
        psi = r * t
        c, s = math.cos(psi), math.sin(psi)
        x += 0.005 * (c * ur - s * vr + cn)
        y += 0.005 * (s * ur + c * vr + ce)
        g = rng.normal(0.0, 0.005, 3)
        a = rng.normal(0.0, 0.05, 3)
        mag = None
        if i % 4 == 0:
            m = rng.normal(0.0, 0.01, 3)
            mag = (0.2 * c + m[0], -0.2 * s + m[1], 0.4 + m[2])
        imu = ImuSample(t, (g[0], g[1], r + g[2]), (-r * vr + a[0], r * ur + a[1], -9.81 + a[2]),
                        mag)
        extra = []
        if i % 4 == 0:
            extra.append(("depth", DepthSample(t, 1.0 + rng.normal(0.0, 0.002))))
        if i % 20 == 0:
            u, v = ur + c * cn + s * ce, vr - s * cn + c * ce
            extra.append(("dvl", DvlVelocity(t, (u, v, 0.0), True, 0.02)))
        if i % 40 == 0:
            extra.append(("fix", PositionFix(t, x + rng.normal(0, 0.05), y + rng.normal(0, 0.05),
                                             0.05)))
            extra.append(("dvl", DvlVelocity(t, (ur, vr, 0.0), False, 0.03)))
        out.append((imu, extra))
    return out


def measure(kind: str = "ekf", iterations: int = 10000, warmup: int = 2000) -> dict:
    est = make_estimator(kind)
    data = _samples(iterations + warmup)
    calls = {"depth": est.update_depth, "dvl": est.update_dvl, "fix": est.update_position}
    plan = [(imu, [(calls[k], s) for k, s in extra]) for imu, extra in data]
    predict, estimate = est.predict, est.estimate
    perf = time.perf_counter
    costs = []
    for imu, updates in plan:
        t0 = perf()
        predict(imu)
        for fn, s in updates:
            fn(s)
        estimate()
        costs.append(perf() - t0)
    us = np.array(costs[warmup:]) * 1e6
    full = np.array([c for c, (_, u) in zip(costs, plan) if len(u) == 4][warmup // 40:]) * 1e6
    return {"estimator": kind, "iterations": iterations,
            "median_us": round(float(np.median(us)), 1),
            "p99_us": round(float(np.percentile(us, 99)), 1),
            "max_us": round(float(us.max()), 1),
            "all_sensors_median_us": round(float(np.median(full)), 1),
            "all_sensors_p99_us": round(float(np.percentile(full, 99)), 1)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=10000)
    ap.add_argument("--estimator", choices=ESTIMATORS, default="ekf")
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.estimator, args.iterations)))


if __name__ == "__main__":
    main()
