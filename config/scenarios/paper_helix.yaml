# Paper case 1 (Sec. 4.1, erratum 8.10): helix Eq. 41 from x = 0.2, y = 0.8, 60 s at 1 ms,
# a 1.0 m/s current along +x switched on at 30 s plus the slowly varying Gauss-Markov part,
# tau_d of Eq. 39, no thrust saturation, no model mismatch.
vehicle: lingrui
gains: paper
dt_s: 0.001
duration_s: 60.0
seed: 1
reference: helix
initial:
  eta: [0.2, 0.8, 0.0, 0.0]     # x m, y m, z m, psi rad
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 0.0
  direction_deg: 0.0            # towards north (+x): the paper gives no direction
  steps:
    - {t_s: 30.0, speed_mps: 1.0}
  gauss_markov: {mu: 1.0, psd: 1.0e-5}   # Eq. 40
disturbance:                    # tau_d = -10 sin(0.2 t) on every axis, Eq. 39
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
tau_limit: null                 # [X N, Y N, Z N, N N m] to saturate; off for the paper benchmark
mismatch: {}                    # plant coefficient scale factors, e.g. {X_u: 1.2}
# Two-process SITL (rov-sitl): ideal actuation and exact sensors, control at the paper's 1 kHz.
frame: direct4
sensors: ideal
control_rate_hz: 1000
controller: OSMC
