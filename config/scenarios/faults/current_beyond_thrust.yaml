# The helix scenario (config/scenarios/helix.yaml), 14 s, with a fault:
# The paper's helix flown for real: realistic IMU, depth and DVL noise, the vectored6 thrusters
# (limits, deadband, 0.1 s lag), control at 200 Hz, a 1 m/s current along +x from the start,
# tau_d of Eq. 39, and an acoustic (USBL) position fix at depth, 5 Hz, 0.05 m: the paper
# assumes a position fix.
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 14.0
seed: 11
reference: helix
initial:
  eta: [0.2, 0.8, 0.0, 0.0]
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 1.0
  direction_deg: 0.0
  gauss_markov: {mu: 1.0, psd: 1.0e-5}
disturbance:
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
frame: vectored6
sensors: realistic
sensor_overrides:
  usbl: {enabled: true, rate_hz: 5.0, sigma_m: 0.05}
home: {lat_deg: 36.07, lon_deg: 120.38}     # Qingdao, where Lingrui-class ROVs inspect cables
# issue 11, a current step beyond the thrust limit: 3 m/s along +y (the vehicle holds about
# 1.5 m/s) from t = 3 s for 4 s. No ArduSub failsafe covers it; expected: the saturation
# (NAMED_VALUE_FLOAT SATURATN) above half the ticks while it lasts, the vehicle pushed off the helix but its heading and depth held (no crash),
# armed in AUTO; after the current returns to its schedule the tracking error comes back down.
faults:
  - {kind: current_step, speed_mps: 3.0, direction_deg: 90.0, at_s: 3.0, for_s: 4.0}
