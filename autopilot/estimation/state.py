"""The EKF's state vector and the scalar helpers of its arithmetic (compiled with the filter,
config/compiled.py: the indices are Final, native constants in its code).

State (14), in this order (``STATE_NAMES``)::

    x, y, z, psi          eta in NED (m, rad)
    u, v, w, r            nu: body (FRD) velocity over ground (m/s, rad/s)
    vc_n, vc_e            horizontal current in NED (m/s); its vertical part is taken as 0
    b_gz                  gyro-z bias (rad/s)
    b_ax, b_ay, b_az      accelerometer biases, body FRD (m/s^2)
"""
from __future__ import annotations

from typing import Any, Final

STATE_NAMES = ("x", "y", "z", "psi", "u", "v", "w", "r", "vc_n", "vc_e",
               "b_gz", "b_ax", "b_ay", "b_az")
N_STATES: Final = 14
IX: Final = 0
IY: Final = 1
IZ: Final = 2
IPSI: Final = 3
IU: Final = 4
IV: Final = 5
IW: Final = 6
IR: Final = 7
IVCN: Final = 8
IVCE: Final = 9
IBG: Final = 10
IBAX: Final = 11
IBAY: Final = 12
IBAZ: Final = 13
assert (N_STATES, IBAZ) == (len(STATE_NAMES), STATE_NAMES.index("b_az"))


def at(i: int, j: int) -> int:
    """(i, j) of an N_STATES x N_STATES matrix in its flat memoryview."""
    return i * N_STATES + j


def flat_view(a: Any) -> Any:
    """A 1-D memoryview on the array's own memory (Any: typeshed's memoryview items are ints;
    a float read is unboxed where it lands)."""
    return memoryview(a.reshape(-1))


def variance(sigma: float, floor: float) -> float:
    """sigma squared, sigma raised to ``floor`` first."""
    if sigma < floor:
        sigma = floor
    return sigma * sigma
