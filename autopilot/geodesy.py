"""Geodetic <-> local NED around the home position (DESIGN 2), for MAVLink's lat/lon fields.

pymap3d gives the exact transformation; a call costs ~0.2 ms of numpy on scalars, too much at
telemetry and sensor rates, so pymap3d is used once, at home, for the tangent plane's scale
(degrees per metre north and east), and each message applies it. Over an ROV's working area
the linearisation error is negligible: about 25 um at 1 km from home.
"""
from __future__ import annotations

import pymap3d


class HomeFrame:
    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float = 0.0):
        self.lat0, self.lon0, self.alt0 = lat_deg, lon_deg, alt_m
        step = 100.0   # m: a chord short enough that the secant is the tangent to 1e-10
        lat_n, lon_n, _ = pymap3d.ned2geodetic(step, 0.0, 0.0, lat_deg, lon_deg, alt_m)
        lat_e, lon_e, _ = pymap3d.ned2geodetic(0.0, step, 0.0, lat_deg, lon_deg, alt_m)
        self.dlat_dn = (lat_n - lat_deg) / step
        self.dlon_de = (lon_e - lon_deg) / step

    def to_geodetic(self, north_m: float, east_m: float, down_m: float = 0.0):
        """(lat deg, lon deg, alt m) of a local NED point."""
        return (self.lat0 + self.dlat_dn * north_m, self.lon0 + self.dlon_de * east_m,
                self.alt0 - down_m)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float = 0.0):
        """(north m, east m, down m) of a geodetic point."""
        return ((lat_deg - self.lat0) / self.dlat_dn, (lon_deg - self.lon0) / self.dlon_de,
                self.alt0 - alt_m)
