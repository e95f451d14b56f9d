# The helix scenario (config/scenarios/helix.yaml), 14 s in real time, with a fault:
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
# The GCS failsafe times the heartbeat's age on the autopilot's wall clock: real time, so that
# FS_GCS_TIMEOUT 5 s is 5 simulated seconds too.
speedup: 1
# issue 11, the GCS failsafe: the helix flown in AUTO with the launcher's scripted ground station
# (sitl/scripted_gcs.py) sending HEARTBEAT at 1 Hz; it falls silent at t = 3 s for 8 s.
# Expected (tests/test_gcs_faults.py), with FS_GCS_ENABLE 2 (ArduSub's default, disarm): "GCS
# heartbeat lost: disarmed" (CRITICAL) FS_GCS_TIMEOUT 5 s after the last heartbeat, so 4-5.5 s
# into the silence (1 Hz heartbeats), HEARTBEAT disarmed; the heartbeat back at 11 s: "GCS
# heartbeat regained" (INFO), still disarmed; the thrusters at zero from the disarm on.
faults:
  - {kind: gcs_silent, at_s: 3.0, for_s: 8.0}
