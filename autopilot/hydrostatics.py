"""Pressure and depth (DESIGN 2): p = p_atm + rho g z, z positive down. One pair for the
sensor input, the telemetry and the simulated pressure sensor."""
from __future__ import annotations

RHO_WATER_KGM3 = 1025.0
GRAVITY_MPS2 = 9.81
P_ATM_PA = 101325.0


def pressure_from_depth(depth_m: float, water_density_kgm3: float = RHO_WATER_KGM3,
                        gravity_mps2: float = GRAVITY_MPS2,
                        atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """Absolute pressure (Pa) at ``depth_m`` (positive down): p = p_atm + rho g z."""
    return atmospheric_pressure_pa + water_density_kgm3 * gravity_mps2 * depth_m


def depth_from_pressure(abs_pressure_pa: float, water_density_kgm3: float = RHO_WATER_KGM3,
                        gravity_mps2: float = GRAVITY_MPS2,
                        atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """Depth (m, positive down) from absolute pressure (Pa): z = (p - p_atm) / (rho g)."""
    return (abs_pressure_pa - atmospheric_pressure_pa) / (water_density_kgm3 * gravity_mps2)
