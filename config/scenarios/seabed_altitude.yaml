# The helix of helix.yaml over a flat seabed at 20 m: the DVL keeps bottom lock (max altitude
# 50 m) and ranges the bottom, its altitude reported as ArduSub's downward rangefinder
# (DISTANCE_SENSOR, RANGEFINDER, SYS_STATUS LASER_POSITION). Everything else as helix.yaml.
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 60.0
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
  dvl:
    bottom_track: {max_altitude_m: 50.0, seabed_depth_m: 20.0}
home: {lat_deg: 36.07, lon_deg: 120.38}
