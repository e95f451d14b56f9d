# Gains for the realistic SITL and the vehicle: 200 Hz control, vectored6 thrusters (about
# 144 N surge, 102 N heave, 26 N m yaw, 0.1 s lag), sensor noise and an estimator in the loop.
# The paper set (paper.yaml) chatters by +-1000 N at 1 kHz (erratum 8.12): these keep every
# loop's bandwidth below the thrusters' lag (tuning notes in docs/tuning.md).
smc:
  K: 1.0
  rho: 0.5
  sigma: 0.1
  eta_dot: ground
dsmc:
  K_eta: 1.0
  rho: 0.3
  sigma: 0.1
  K_v: 1.0
  Psi: 5.0
  Gamma: [40.0, 40.0, 40.0, 5.0]
  theta: 0.2
observer:
  alpha: 1.0
  zero_omega_start: false
pid:
  pos_P: 1.0
  vel_P: 4.0
  vel_I: 2.0
  vel_D: 0.0
  vel_IMAX: 2.0
