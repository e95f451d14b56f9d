# Paper case 2 (Sec. 4.2, errata 8.9 and 8.10): the comb cruise of Eq. 45 from rest at the
# origin to the surface (~150 s), a current on during the comb (30-130 s) along +x; the
# benchmark sweeps its speed from 0 to 5 m/s (sweep_mps).
vehicle: lingrui
gains: paper
dt_s: 0.001
duration_s: 149.8
seed: 2
reference: comb
initial:
  eta: [0.0, 0.0, 0.0, 0.0]
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 0.0
  direction_deg: 0.0
  steps:
    - {t_s: 30.0, speed_mps: 1.0}     # overridden by each sweep point
    - {t_s: 130.0, speed_mps: 0.0}
  gauss_markov: {mu: 1.0, psd: 1.0e-5}
disturbance:
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
tau_limit: null
mismatch: {}
sweep_mps: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
