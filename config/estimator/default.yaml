# State estimator (DESIGN 4.2), loaded by autopilot/estimation/config.py.
# EKF state: [x, y, z, psi, u, v, w, r, vc_n, vc_e, b_gz, b_ax, b_ay, b_az]
#   eta (NED, m / rad), nu = body velocity over ground (m/s, rad/s), the horizontal current in
#   NED (m/s), the gyro-z bias (rad/s) and the accelerometer biases (m/s^2, body FRD).
# Noise densities follow DESIGN 6 (sigma of one sample = density / sqrt(dt)), a little
# inflated for what the 4-DOF kinematics leave out (vibration, lever arm, roll/pitch wobble).
gravity_mps2: 9.81                   # m/s^2, added to the accelerometer's z (FRD) specific force

process:
  gyro_noise_density: 4.0e-4         # rad/s/sqrt(Hz), gyro white noise (DESIGN 6: ~3.4e-4)
  accel_noise_density: 6.0e-3        # m/s^2/sqrt(Hz), accelerometer white noise (DESIGN 6: ~4e-3)
  gyro_bias_random_walk: 2.0e-5      # rad/s/sqrt(s), drift of the gyro-z bias
  accel_bias_random_walk: 3.0e-4     # m/s^2/sqrt(s), drift of each accelerometer bias
  position_noise_density: 2.0e-3     # m/sqrt(s), model error of eta' = J(psi) nu (x, y and z)
  current_noise_density: 1.0e-2      # m/s/sqrt(s), white noise driving each current component
  current_time_constant_s: 0.0       # s, first-order Gauss-Markov correlation time of the
                                     #   current; 0 makes it a random walk

initial_sigma:                       # 1-sigma of the state at reset; x/y, z and psi are set
                                     # from their first fix / depth / mag sample instead
  position_m: 10.0                   # m, x and y before the first position fix
  depth_m: 1.0                       # m, z before the first depth sample
  heading_rad: 3.1416                # rad, psi before the first magnetometer sample
  velocity_mps: 0.5                  # m/s, u, v, w
  yaw_rate_radps: 0.1                # rad/s, r
  current_mps: 0.5                   # m/s, vc_n and vc_e
  gyro_bias_radps: 0.005             # rad/s
  accel_bias_mps2: 0.1               # m/s^2

measurement:
  depth_sigma_m: 0.003               # m, depth sensor (DESIGN 6: ~2 mm of water)
  mag_noise_gauss: 0.01              # gauss, per-axis magnetometer noise (DESIGN 6: ~1 uT);
                                     #   heading sigma = this / |horizontal field|
  heading_sigma_min_rad: 0.005       # rad, floor on that heading sigma
  mag_declination_rad: 0.0           # rad, added to atan2(-m_y, m_x) (true = magnetic + decl.)
  min_position_sigma_m: 0.005        # m, floor on PositionFix.sigma_m
  min_dvl_sigma_mps: 0.002           # m/s, floor on DvlVelocity.sigma_mps

gate:
  position_chi2: 13.8                # chi-square (2 dof) gate on a fix's innovation (99.9 %)
  position_reinit_after: 10          # after this many consecutive gated fixes the next one
                                     #   re-initialises x, y (0: never)
  velocity_sigma: 5.0                # a DVL sample whose innovation passes this many sigma on
                                     #   any axis is not fused (ArduPilot's EK3_VEL_I_GATE 500)
  heading_sigma: 5.0                 # the same for a compass heading (EK3_MAG_I_GATE is 3
                                     #   sigma there; 5 here keeps nominal runs unaffected)

position_valid_sigma_m: 5.0          # m, position_valid is False once position_sigma_m exceeds it
max_step_s: 0.02                     # s, a longer predict interval is split into sub-steps
max_substeps: 100                    # at most this many sub-steps per predict (longer gaps take
                                     #   longer sub-steps)
