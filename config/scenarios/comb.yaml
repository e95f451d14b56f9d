# The paper's comb cruise (Eq. 45) flown for real: realistic sensors with the USBL fix,
# vectored6 thrusters, 200 Hz control, a 1 m/s current along +x during the cruise (30-130 s).
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 149.8
seed: 12
reference: comb
initial:
  eta: [0.0, 0.0, 0.0, 0.0]
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 0.0
  direction_deg: 0.0
  steps:
    - {t_s: 30.0, speed_mps: 1.0}
    - {t_s: 130.0, speed_mps: 0.0}
  gauss_markov: {mu: 1.0, psd: 1.0e-5}
disturbance:
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
frame: vectored6
sensors: realistic
sensor_overrides:
  usbl: {enabled: true, rate_hz: 5.0, sigma_m: 0.05}
home: {lat_deg: 36.07, lon_deg: 120.38}
