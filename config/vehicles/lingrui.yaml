# "Lingrui" ROV: paper Table 1 (specification) and Table 2 (hydrodynamic coefficients),
# Table 2 read with its first column shifted back by one row (DESIGN.md section 5, erratum 8.1).
name: lingrui
mass_kg: 20.0
inertia_z_kgm2: 4.68
volume_m3: 0.0208            # buoyancy 1025 * 9.81 * 0.0208 = 209.1 N against 196.2 N weight
dimensions_m: [0.44, 0.33, 0.30]
max_depth_m: 100.0
water_density_kgm3: 1025.0
gravity_mps2: 9.81
added_mass:                  # kg, kg m^2 (negative by SNAME convention)
  X_udot: -17.25
  Y_vdot: -20.22
  Z_wdot: -32.73
  N_rdot: -1.538
linear_damping:              # N s/m, N m s
  X_u: -35.17
  Y_v: -42.58
  Z_w: -102.22
  N_r: -7.869
quadratic_damping:           # N s^2/m^2, N m s^2
  X_uu: -9.44
  Y_vv: -13.53
  Z_ww: -35.62
  N_rr: -10.65
