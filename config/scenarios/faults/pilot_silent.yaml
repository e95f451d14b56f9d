# The helix scenario (config/scenarios/helix.yaml), 12 s in real time, with a fault:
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
  usbl: {enabled: true, rate_hz: 5.0, sigma_m: 0.05}
home: {lat_deg: 36.07, lon_deg: 120.38}     # Qingdao, where Lingrui-class ROVs inspect cables
# Real time: the scripted ground station paces its messages on the wall clock (and the GCS
# heartbeat's age is wall time), the pilot failsafe times MANUAL_CONTROL's age in sim time.
speedup: 1
# issue 11, the pilot-input failsafe: the helix flown in AUTO with the launcher's scripted ground
# station (sitl/scripted_gcs.py) sending HEARTBEAT at 1 Hz and neutral MANUAL_CONTROL at 10 Hz;
# the MANUAL_CONTROL stops at t = 3 s for 5 s (the heartbeat goes on: no GCS failsafe). Run with
# FS_PILOT_INPUT 2 (ArduSub's default 1 only warns: benchmarks/failsafes.py sets it in the run's
# --state). Expected (tests/test_gcs_faults.py): "Lost manual control" (CRITICAL)
# FS_PILOT_TIMEOUT 3 s after the last MANUAL_CONTROL, so about t = 6 s, HEARTBEAT disarmed; the
# sticks back at 8 s clear the failsafe, the vehicle stays disarmed and the thrusters at zero.
faults:
  - {kind: pilot_silent, at_s: 3.0, for_s: 5.0}
