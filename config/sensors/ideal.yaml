# Ideal sensors: exact values (no noise, no bias) on every call, a position fix (source 'gps',
# sigma 0) at any depth, both DVL tracks, no USBL. The IMU follows the SITL's control rate when
# it sets one. Only the physical constants below may be given with `ideal: true`.
ideal: true
environment:                          # as in realistic.yaml (DESIGN 2)
  water_density_kgm3: 1025.0
  gravity_mps2: 9.81
  atmospheric_pressure_pa: 101325.0
  water_temperature_c: 15.0
  magnetic_field_ned_gauss: [0.2, 0.0, 0.4]   # north, east, down (G)
