"""Tracking metrics, paper Eq. 42-44 as read in erratum 8.11 (3-D distance e = |p_d - p|)."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

SETTLE_BAND_M = 0.01   # the paper's boundary layer: "returns to within 0.01 m"


def position_error_m(p_d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """e_k = |p_d,k - p_k| for (n, 3) arrays of desired and actual positions."""
    return np.linalg.norm(np.asarray(p_d, float) - np.asarray(p, float), axis=1)


def overshoot_m(t: np.ndarray, e: np.ndarray, t_step: float) -> float:
    """Largest error at or after the current step (0 with no samples there)."""
    after = e[np.asarray(t) >= t_step]
    return float(after.max()) if after.size else 0.0


def transient_s(t: np.ndarray, e: np.ndarray, t_step: float,
                band_m: float = SETTLE_BAND_M) -> float | None:
    """Time from the step until e stays within ``band_m``; 0 if it never leaves the band,
    None if it has not settled by the end of the run."""
    t = np.asarray(t)
    idx = np.nonzero(t >= t_step)[0]
    if idx.size == 0:
        return 0.0
    outside = idx[e[idx] > band_m]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - t_step)


def mae_m(e: np.ndarray) -> float:
    return float(np.mean(e))          # Eq. 43


def rmse_m(e: np.ndarray) -> float:
    return float(math.sqrt(np.mean(np.square(e))))   # Eq. 44


@dataclass
class TrackingMetrics:
    overshoot_m: float
    transient_s: float | None
    mae_m: float
    rmse_m: float

    def as_dict(self) -> dict:
        return asdict(self)


def tracking_metrics(t: np.ndarray, p_d: np.ndarray, p: np.ndarray,
                     t_step: float) -> TrackingMetrics:
    e = position_error_m(p_d, p)
    return TrackingMetrics(overshoot_m(t, e, t_step), transient_s(t, e, t_step),
                           mae_m(e), rmse_m(e))


class RecentSamples:
    """The last ``capacity`` values of a per-tick wall-time figure (round trip, bus wait), for
    its percentiles: a fixed ring, so a run of any length holds at most ``capacity`` floats."""

    def __init__(self, capacity: int = 1 << 16):
        self._ring = np.empty(capacity)
        self._next = 0
        self.count = 0                 # every value ever added

    def append(self, value: float) -> None:
        self._ring[self._next] = value
        self._next = (self._next + 1) % len(self._ring)
        self.count += 1

    def values(self) -> np.ndarray:
        return self._ring[:min(self.count, len(self._ring))]

    def __len__(self) -> int:
        return min(self.count, len(self._ring))
