"""Typed messages between the pipeline stages (DESIGN section 4).

Vectors are plain 4-tuples in the model's order [x, y, z, psi] / [u, v, w, r]: the stages run
at up to 1 kHz in pure Python, and tuples of floats are the cheapest immutable vectors there.
"""
from __future__ import annotations

from dataclasses import dataclass

Vec4 = tuple[float, float, float, float]
ZERO4: Vec4 = (0.0, 0.0, 0.0, 0.0)


@dataclass(slots=True)
class Reference:
    """Desired pose and its first two time derivatives in NED (m, rad; m/s, rad/s; m/s^2, rad/s^2)."""

    eta_d: Vec4
    deta_d: Vec4
    ddeta_d: Vec4


@dataclass(slots=True)
class VehicleState:
    """Measured or estimated state: pose eta (NED), body velocity over ground nu, and through
    the water nu_r (their difference is the current seen in the body frame)."""

    eta: Vec4
    nu: Vec4
    nu_r: Vec4
