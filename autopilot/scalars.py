"""The model's scalar helpers that run on every tick (compiled with mypyc, config/compiled.py):
the heading wrap ``ssa``, the input checks ``isfinite`` and ``finite``, ``unit_clip`` and
n(nu) = C(nu) nu + D(nu) nu + g in scalar form (Eq. 7-9). ``autopilot.model`` re-exports them with its matrices;
the compiled modules call these directly, as native calls.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from autopilot.model import Vec4, VehicleParams


def ssa(angle_rad: float) -> float:
    """Smallest signed angle: wrap to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def isfinite(x: float) -> bool:
    """``math.isfinite(x)`` as native code: mypyc has no primitive for it (a call through the
    math module costs ~100x this); x - x is 0.0 for every finite x and NaN for inf and NaN."""
    return x - x == 0.0


def unit_clip(x: float) -> float:
    """x held to [-1, 1] (a normalised thruster command), as native code: ``min`` and ``max``
    are Python calls when compiled."""
    return 1.0 if x > 1.0 else -1.0 if x < -1.0 else x


def finite(*values: object) -> bool:
    """True when every value is a finite number: False for NaN, inf, None or a non-number (the
    check at every input, where a decoded field may be any of those)."""
    try:
        for v in values:
            if isinstance(v, float):
                if not v - v == 0.0:        # isfinite(v)
                    return False
            elif not math.isfinite(v):      # type: ignore[arg-type]
                return False
    except TypeError:
        return False
    return True


class NTerms:
    """n(u, v, w, r) = C(nu) nu + D(nu) nu + g (Eq. 7-9) in scalar form, what the matrices of
    ``autopilot.model`` multiply out to, over the parameters' plain floats."""

    def __init__(self, p: VehicleParams):
        self.m11, self.m22, self.dm = p.m11, p.m22, p.m22 - p.m11
        self.Xu, self.Yv, self.Zw, self.Nr = p.X_u, p.Y_v, p.Z_w, p.N_r
        self.Xuu, self.Yvv, self.Zww, self.Nrr = p.X_uu, p.Y_vv, p.Z_ww, p.N_rr
        self.gz = p.g_z

    def n(self, u: float, v: float, w: float, r: float) -> Vec4:
        return (-self.m22 * v * r - (self.Xu + self.Xuu * abs(u)) * u,
                self.m11 * u * r - (self.Yv + self.Yvv * abs(v)) * v,
                -(self.Zw + self.Zww * abs(w)) * w + self.gz,
                self.dm * u * v - (self.Nr + self.Nrr * abs(r)) * r)

    def __call__(self, u: float, v: float, w: float, r: float) -> Vec4:
        return self.n(u, v, w, r)
