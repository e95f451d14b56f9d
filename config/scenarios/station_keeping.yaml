# Hold a point at 5 m depth, heading north into a 1.5 m/s current flowing south, with
# Gauss-Markov gusts (mu 0.2 1/s, intensity 0.01: about 0.16 m/s 1-sigma, 5 s correlation):
# near the vectored6 frame's limit (drag at 1.5 m/s is 74 N of its 144 N forward surge; with the
# current from behind only 113 N of reverse thrust). Realistic sensors with the USBL fix, 200 Hz.
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 60.0
seed: 13
reference: hold
hold: [0.0, 0.0, 5.0, 0.0]
initial:
  eta: [0.0, 0.0, 5.0, 0.0]
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 1.5
  direction_deg: 180.0          # flowing south: the vehicle faces into it, as a pilot would
  gauss_markov: {mu: 0.2, psd: 0.01}
disturbance:
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
frame: vectored6
sensors: realistic
sensor_overrides:
  usbl: {enabled: true, rate_hz: 5.0, sigma_m: 0.05}
home: {lat_deg: 36.07, lon_deg: 120.38}
