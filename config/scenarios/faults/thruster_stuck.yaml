# The helix scenario (config/scenarios/helix.yaml), 12 s, with a fault:
# The paper's helix flown for real: realistic IMU, depth and DVL noise, the vectored6 thrusters
# (limits, deadband, 0.1 s lag), control at 200 Hz, a 1 m/s current along +x from the start,
# tau_d of Eq. 39, and an acoustic (USBL) position fix at depth, 5 Hz, 0.05 m: the paper
# assumes a position fix.
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 12.0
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
# issue 11, a thruster stuck at half forward (front_right, a jammed ESC: 17 N whatever it is
# sent) from t = 3 s, on the HIL thrusters. No failsafe covers it (ArduSub has none, and on HIL
# there is no ESC feedback to notice it): the allocator keeps counting on that thruster, the
# others saturate, and the vehicle is pushed off the helix. Expected
# (tests/test_failsafe_scenarios.py): armed in AUTO to the end, depth held within 0.1 m, the
# heading within 45 deg of its reference (no crash), the saturation (NAMED_VALUE_FLOAT SATURATN)
# above half the ticks.
thruster_faults:
  - {thruster: 0, at_s: 3.0, kind: stuck, command: 0.5}
