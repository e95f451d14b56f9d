# The paper's Section 4.1 gains, for the 1 kHz paper benchmark. A scalar applies to all four
# axes (surge, sway, heave, yaw); a list gives one value per axis.
# DESIGN 8.12: with these gains the sampled inner loop is only marginally stable at 1 ms
# (dt*Gamma/(theta*M_ii) > 2, the thrust chatters) and the outer loop breaks at 10 ms; the
# realistic SITL (thrust limits, noise, 200 Hz) gets its own gain set.
smc:                 # conventional SMC, Eq. 14-19: "identical to the outer loop" of DSMC
  K: 1.0             # 1/s, sliding-surface slope (the paper's "c" in Eq. 17/19, erratum 8.5)
  rho: 3.0           # m/s^2, switching gain of rho*arctan(S/sigma)
  sigma: 0.01        # boundary-layer thickness
  eta_dot: ground    # eta' inside S: ground (J nu, closest to Table 3) or water (J nu_r)
dsmc:                # double-loop SMC, Eq. 20-31
  K_eta: 1.0         # 1/s, outer sliding surface S_eta = eta_e + K_eta int(eta_e)
  rho: 3.0           # m/s, outer switching gain
  sigma: 0.01        # outer boundary layer
  K_v: 1.0           # 1/s, inner sliding surface s_v = v_e + K_v int(v_e)
  Psi: 20.0          # adaptive gain of the unknown-dynamics estimate (Eq. 30)
  Gamma: 1000.0      # N, inner switching gain (Eq. 29)
  theta: 0.01        # inner boundary layer
observer:            # ocean-current observer, Eq. 38
  alpha: 3.0         # 1/s, estimation error decays as exp(-alpha t)
  zero_omega_start: false   # true: the paper's omega(0) = 0 start (erratum 8.8 variant)
pid:                 # cascaded baseline as ArduSub users run it (not in the paper):
                     # position P -> body velocity PID, reference velocity and acceleration
                     # fed forward, output scaled by M (so gains are per unit mass)
  pos_P: 2.0         # 1/s
  vel_P: 12.0        # 1/s
  vel_I: 20.0        # 1/s^2
  vel_D: 0.0         # dimensionless
  vel_IMAX: 5.0      # m/s^2, bound on the integrator's contribution
